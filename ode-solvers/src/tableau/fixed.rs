//! The six fixed-step methods: Euler, midpoint, Heun 2 and 3, the two fourth-order rules.

use super::Tableau;

impl Tableau {
    /// Forward Euler, order 1 (Euler 1768).
    pub fn euler() -> Self {
        Self::fixed("euler", vec![vec![]], vec![1.0], vec![0.0], 1)
    }

    /// Explicit midpoint rule, order 2 (Runge 1895): `k₂ = f(t + h/2, y + h/2·k₁)`, `y₁ = y + h·k₂`.
    pub fn midpoint() -> Self {
        Self::fixed(
            "midpoint",
            vec![vec![], vec![0.5]],
            vec![0.0, 1.0],
            vec![0.0, 0.5],
            2,
        )
    }

    /// Heun's method (explicit trapezoid), order 2 (Heun 1900).
    pub fn heun2() -> Self {
        Self::fixed(
            "heun2",
            vec![vec![], vec![1.0]],
            vec![0.5, 0.5],
            vec![0.0, 1.0],
            2,
        )
    }

    /// Heun's third-order method: `c = (0, 1/3, 2/3)`, `a₃₂ = 2/3`, `b = (1/4, 0, 3/4)`
    /// (Heun 1900; Hairer–Nørsett–Wanner I, Table II.1.1).
    pub fn heun3() -> Self {
        Self::fixed(
            "heun3",
            vec![vec![], vec![1.0 / 3.0], vec![0.0, 2.0 / 3.0]],
            vec![0.25, 0.0, 0.75],
            vec![0.0, 1.0 / 3.0, 2.0 / 3.0],
            3,
        )
    }

    /// Kutta's 3/8 rule, order 4 (Kutta 1901) — torchdiffeq's `rk4` and the paper's choice:
    /// `c = (0, 1/3, 2/3, 1)`, `b = (1/8, 3/8, 3/8, 1/8)`.
    pub fn rk4_three_eighths() -> Self {
        Self::fixed(
            "rk4",
            vec![
                vec![],
                vec![1.0 / 3.0],
                vec![-1.0 / 3.0, 1.0],
                vec![1.0, -1.0, 1.0],
            ],
            vec![0.125, 0.375, 0.375, 0.125],
            vec![0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0],
            4,
        )
    }

    /// The classic fourth-order Runge–Kutta method (Kutta 1901): `b = (1/6, 1/3, 1/3, 1/6)`.
    pub fn rk4_classic() -> Self {
        Self::fixed(
            "rk4-classic",
            vec![vec![], vec![0.5], vec![0.0, 0.5], vec![0.0, 0.0, 1.0]],
            vec![1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0],
            vec![0.0, 0.5, 0.5, 1.0],
            4,
        )
    }
}
