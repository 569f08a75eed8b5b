//! The one reader for CSV files of numbers (point files, action files, `metrics.csv`,
//! `visited.csv`, saved covering sets): one row per line, comma-separated fields, an
//! optional header (a first row whose fields are all non-numbers), blank lines
//! ignored. Errors name the file, the row (1-based, as in an editor), the column and
//! the bad value, or the inconsistent column count.

use std::path::{Path, PathBuf};
use std::str::FromStr;

/// A table of numbers, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct NumberTable<T> {
    /// Column count (0 for a file without data rows, when allowed).
    pub cols: usize,
    /// The values, row-major.
    pub values: Vec<T>,
    /// Header fields, when the first row was a header.
    pub header: Option<Vec<String>>,
}

impl<T> NumberTable<T> {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.values.len().checked_div(self.cols).unwrap_or(0)
    }

    /// Row `i`.
    pub fn row(&self, i: usize) -> &[T] {
        &self.values[i * self.cols..(i + 1) * self.cols]
    }

    /// Every row.
    pub fn iter_rows(&self) -> impl Iterator<Item = &[T]> {
        self.values.chunks_exact(self.cols.max(1))
    }
}

/// How to read a file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReadOptions<T> {
    /// The value of an empty field (None: an empty field is an error).
    pub empty: Option<T>,
    /// Columns every row must have (None: as many as the first data row).
    pub width: Option<usize>,
    /// Whether a file without data rows is an error.
    pub require_rows: bool,
    /// Whether every value must be finite (no `inf`, `nan`).
    pub finite: bool,
    /// What the columns are, for messages (e.g. "one column per action dimension").
    pub what: &'static str,
}

impl<T> Default for ReadOptions<T> {
    fn default() -> Self {
        ReadOptions {
            empty: None,
            width: None,
            require_rows: true,
            finite: false,
            what: "numbers separated by commas",
        }
    }
}

/// Errors reading a CSV file of numbers.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A field is not a number.
    #[error("{path}: row {row}, column {col}: '{value}' is not a number ({what}; only the first row may be a header)")]
    BadNumber {
        /// The file.
        path: PathBuf,
        /// 1-based row (line) number.
        row: usize,
        /// 1-based column.
        col: usize,
        /// The text found.
        value: String,
        /// What the columns are.
        what: &'static str,
    },
    /// A value is not finite where finite values are required.
    #[error("{path}: row {row}, column {col}: {value} is not finite{}", if *beyond { " in the 32-bit floats it is read into (their range is ±3.4e38)" } else { "" })]
    NonFinite {
        /// Whether the text is a finite number that the type read into cannot hold.
        beyond: bool,
        /// The file.
        path: PathBuf,
        /// 1-based row.
        row: usize,
        /// 1-based column.
        col: usize,
        /// The text found.
        value: String,
    },
    /// A row has another number of columns than expected.
    #[error("{path}: row {row} has {got} columns, expected {expected} ({why})")]
    Columns {
        /// The file.
        path: PathBuf,
        /// 1-based row.
        row: usize,
        /// Columns found.
        got: usize,
        /// Columns expected.
        expected: usize,
        /// Why that many: "as in row N" or what the columns are.
        why: String,
    },
    /// The file holds no data row.
    #[error("{path}: no data rows (expected one row per line, {what})")]
    Empty {
        /// The file.
        path: PathBuf,
        /// What the columns are.
        what: &'static str,
    },
}

/// `text` without a last line that lacks its newline (what a process killed while
/// writing leaves behind).
pub fn complete_lines(text: &str) -> &str {
    if text.is_empty() || text.ends_with('\n') {
        text
    } else {
        &text[..text.rfind('\n').map_or(0, |i| i + 1)]
    }
}

/// Number types the reader can check for finiteness.
pub trait Finite {
    /// Whether the value is finite.
    fn is_finite_value(&self) -> bool;
}

impl Finite for f32 {
    fn is_finite_value(&self) -> bool {
        self.is_finite()
    }
}

impl Finite for f64 {
    fn is_finite_value(&self) -> bool {
        self.is_finite()
    }
}

/// Parses CSV text; `path` is only used in messages.
pub fn parse<T: FromStr + Copy + Finite>(
    text: &str,
    path: &Path,
    opts: &ReadOptions<T>,
) -> Result<NumberTable<T>, CsvError> {
    let mut cols = opts.width.unwrap_or(0);
    let mut first_row = 0usize;
    let mut values = Vec::new();
    let mut header = None;
    let mut seen_any = false;
    for (i, line) in text.lines().enumerate() {
        let row = i + 1;
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let parse_one = |f: &str| -> Option<T> {
            if f.is_empty() {
                opts.empty
            } else {
                f.parse::<T>().ok()
            }
        };
        if !seen_any {
            seen_any = true;
            // A first row of non-numbers only is a header; one that mixes numbers in is
            // a bad data row, reported below.
            if fields
                .iter()
                .all(|f| !f.is_empty() && f.parse::<T>().is_err())
            {
                header = Some(fields.iter().map(|s| s.to_string()).collect());
                continue;
            }
        }
        if cols == 0 {
            cols = fields.len();
            first_row = row;
        } else if fields.len() != cols {
            return Err(CsvError::Columns {
                path: path.to_path_buf(),
                row,
                got: fields.len(),
                expected: cols,
                why: match opts.width {
                    Some(_) => opts.what.to_string(),
                    None => format!("as in row {first_row}"),
                },
            });
        }
        for (c, f) in fields.iter().enumerate() {
            match parse_one(f) {
                Some(v) if opts.finite && !v.is_finite_value() => {
                    return Err(CsvError::NonFinite {
                        beyond: f.trim().parse::<f64>().is_ok_and(f64::is_finite),
                        path: path.to_path_buf(),
                        row,
                        col: c + 1,
                        value: f.to_string(),
                    })
                }
                Some(v) => values.push(v),
                None => {
                    return Err(CsvError::BadNumber {
                        path: path.to_path_buf(),
                        row,
                        col: c + 1,
                        value: f.to_string(),
                        what: opts.what,
                    })
                }
            }
        }
    }
    if values.is_empty() && opts.require_rows {
        return Err(CsvError::Empty {
            path: path.to_path_buf(),
            what: opts.what,
        });
    }
    Ok(NumberTable {
        cols,
        values,
        header,
    })
}

/// Reads a CSV file of numbers.
pub fn read<T: FromStr + Copy + Finite>(
    path: &Path,
    opts: &ReadOptions<T>,
) -> Result<NumberTable<T>, CsvError> {
    let text = std::fs::read_to_string(path).map_err(|source| CsvError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse(&text, path, opts)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p<T: FromStr + Copy + Finite>(
        text: &str,
        o: &ReadOptions<T>,
    ) -> Result<NumberTable<T>, CsvError> {
        parse(text, Path::new("f.csv"), o)
    }

    #[test]
    fn header_rows_blank_lines_and_empty_cells() {
        let t = p::<f64>("a,b\n\n1,2\n 3 , 4 \n", &ReadOptions::default()).unwrap();
        assert_eq!(t.header, Some(vec!["a".into(), "b".into()]));
        assert_eq!((t.rows(), t.cols), (2, 2));
        assert_eq!(t.row(1), &[3.0, 4.0]);
        let o = ReadOptions {
            empty: Some(f64::NAN),
            ..ReadOptions::default()
        };
        let t = p::<f64>("x,y\n1,\n", &o).unwrap();
        assert!(t.row(0)[1].is_nan());
        assert!(p::<f64>("x,y\n1,\n", &ReadOptions::default()).is_err());
    }

    #[test]
    fn partial_last_lines_and_crlf() {
        assert_eq!(complete_lines("a,b\n1,2\n3,"), "a,b\n1,2\n");
        assert_eq!(complete_lines("a,b\n1,2\n"), "a,b\n1,2\n");
        assert_eq!(complete_lines("1,2"), "");
        let t = p::<f64>("a,b\r\n1,2\r\n", &ReadOptions::default()).unwrap();
        assert_eq!((t.rows(), t.row(0)), (1, &[1.0, 2.0][..]));
        // A header of another width than the data is allowed; the data must agree.
        let t = p::<f64>("a,b,c\n1,2\n", &ReadOptions::default()).unwrap();
        assert_eq!(t.cols, 2);
        // A fixed width holds for the data rows, not the header.
        let o = ReadOptions {
            width: Some(2),
            ..ReadOptions::default()
        };
        assert!(p::<f64>("x\n1,2\n", &o).is_ok());
    }

    #[test]
    fn errors_name_row_column_and_value() {
        let e = p::<f32>("1,2\n3,x\n", &ReadOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("row 2, column 2: 'x'"), "{e}");
        let e = p::<f32>("1,2\n3\n", &ReadOptions::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("row 2 has 1 columns, expected 2 (as in row 1)"),
            "{e}"
        );
        let o = ReadOptions {
            width: Some(3),
            what: "three things",
            ..ReadOptions::default()
        };
        let e = p::<f32>("1,2\n", &o).unwrap_err().to_string();
        assert!(e.contains("expected 3 (three things)"), "{e}");
        // A header mixing numbers in is a data row with a bad number.
        let e = p::<f32>("a,1\n", &ReadOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("row 1, column 1: 'a'"), "{e}");
        assert!(matches!(
            p::<f32>("a,b\n", &ReadOptions::default()),
            Err(CsvError::Empty { .. })
        ));
        let o = ReadOptions {
            require_rows: false,
            ..ReadOptions::<f32>::default()
        };
        assert_eq!(p::<f32>("a,b\n", &o).unwrap().rows(), 0);
        let o = ReadOptions {
            finite: true,
            ..ReadOptions::<f64>::default()
        };
        let e = p::<f64>("1\ninf\n", &o).unwrap_err().to_string();
        assert!(e.contains("row 2, column 1: inf is not finite"), "{e}");
    }
}
