//! Subcommand implementations.

/// `println!` that returns the write's `io::Result` instead of panicking: a reader that closes
/// the pipe early (`odemorph … | head`) ends the command, and `main` exits quietly on it.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*)
    }};
}

/// `print!` as [`outln!`] does it: the write's `io::Result`, never a panic.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        write!(std::io::stdout().lock(), $($arg)*)
    }};
}

pub mod ablate;
pub mod bench;
pub mod check;
pub mod eval;
pub mod field;
pub mod fields_grid;
pub mod kin;
pub mod ode;
pub mod reach;
pub mod train;
pub mod upgrade;
