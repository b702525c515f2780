//! CSV output: every table the project writes goes through [`CsvTable`], so fields that contain
//! a comma, a quote or a line break are quoted (RFC 4180) and any standard reader parses them.

use std::path::Path;

use anyhow::{Result, bail};

/// A CSV table: a header and rows of already formatted fields, all of the header's length.
#[derive(Debug, Clone)]
pub struct CsvTable {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl CsvTable {
    /// An empty table with these column names.
    pub fn new(header: &[&str]) -> Self {
        Self {
            header: header.iter().map(|s| (*s).to_string()).collect(),
            rows: Vec::new(),
        }
    }

    /// Appends a row.
    ///
    /// # Panics
    /// If the row's length differs from the header's (a programming error).
    #[track_caller]
    pub fn push(&mut self, row: Vec<String>) {
        assert_eq!(
            row.len(),
            self.header.len(),
            "CSV row of {} fields under a header of {}",
            row.len(),
            self.header.len()
        );
        self.rows.push(row);
    }

    /// The table as CSV text, quoted where needed, one `\n`-terminated line per record.
    ///
    /// ```
    /// let mut t = learn::csv_table::CsvTable::new(&["name", "setting"]);
    /// t.push(vec!["dopri5".into(), "rtol 1e-6, atol 1e-8".into()]);
    /// assert_eq!(t.to_text().unwrap(), "name,setting\ndopri5,\"rtol 1e-6, atol 1e-8\"\n");
    /// ```
    ///
    /// # Errors
    /// Only if the CSV writer fails, which it does not on an in-memory buffer.
    pub fn to_text(&self) -> Result<String> {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(&self.header)?;
        for r in &self.rows {
            w.write_record(r)?;
        }
        let bytes = w
            .into_inner()
            .map_err(|e| anyhow::anyhow!("{}", e.error()))?;
        match String::from_utf8(bytes) {
            Ok(s) => Ok(s),
            Err(_) => bail!("CSV output is not UTF-8"),
        }
    }

    /// Writes the table to `path` atomically (temporary file and rename).
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn write(&self, path: &Path) -> Result<()> {
        diffeo_ds::write_atomically(path, self.to_text()?.as_bytes())?;
        Ok(())
    }
}
