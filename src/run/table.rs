//! The CSV tables of a run directory: one column list per table ([`Schema`]) generates its
//! header and its rows, and [`Table`] is the one reader, by column name, with the file and
//! line in every error.

use crate::error::{Error, Result};
use crate::io::fmt_f64;
use std::path::{Path, PathBuf};

/// One value of a row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value<'a> {
    /// A count or an index.
    Int(u64),
    /// A float, written with round-trip precision ([`fmt_f64`]); NaN for "not computed".
    Real(f64),
    /// A flag, written 0 or 1.
    Flag(bool),
    /// A float that may be absent, written as an empty field.
    Maybe(Option<f64>),
    /// A count that may be absent, written as an empty field.
    MaybeInt(Option<u64>),
    /// A text field (no commas).
    Text(&'a str),
}

impl Value<'_> {
    fn write(&self, out: &mut String) {
        match *self {
            Value::Int(v) => out.push_str(&v.to_string()),
            Value::Real(v) => out.push_str(&fmt_f64(v)),
            Value::Flag(v) => out.push(if v { '1' } else { '0' }),
            Value::Maybe(v) => {
                if let Some(v) = v {
                    out.push_str(&fmt_f64(v))
                }
            }
            Value::MaybeInt(v) => {
                if let Some(v) = v {
                    out.push_str(&v.to_string())
                }
            }
            Value::Text(v) => out.push_str(v),
        }
    }
}

/// A column: its header name and how a row record gives its value.
pub struct Column<R> {
    /// Header name.
    pub name: &'static str,
    /// The value of a record.
    pub value: fn(&R) -> Value<'_>,
}

/// A [`Column`] from its header name and a closure giving the value of a record:
/// `column!("step", |s| Value::Int(s.step))`.
#[macro_export]
macro_rules! column {
    ($name:literal, $value:expr) => {
        $crate::run::table::Column {
            name: $name,
            value: $value,
        }
    };
}

/// The column list of one table, over row records `R`.
pub struct Schema<R: 'static> {
    /// The columns, in file order.
    pub columns: &'static [Column<R>],
}

impl<R> Schema<R> {
    /// The header line (no newline).
    pub fn header(&self) -> String {
        let names: Vec<&str> = self.columns.iter().map(|c| c.name).collect();
        names.join(",")
    }

    /// The row of `r` (no newline).
    pub fn row(&self, r: &R) -> String {
        let mut s = String::new();
        for (k, c) in self.columns.iter().enumerate() {
            if k > 0 {
                s.push(',');
            }
            (c.value)(r).write(&mut s);
        }
        s
    }

    /// The header and one row per record, each ending in a newline.
    pub fn text<'r>(&self, rows: impl IntoIterator<Item = &'r R>) -> String
    where
        R: 'r,
    {
        let mut s = self.header();
        s.push('\n');
        for r in rows {
            s.push_str(&self.row(r));
            s.push('\n');
        }
        s
    }

    /// The column names.
    pub fn names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.columns.iter().map(|c| c.name)
    }
}

/// A CSV table read by header name. Blank lines are skipped; every row must have the header's
/// number of fields.
#[derive(Clone, Debug)]
pub struct Table {
    path: PathBuf,
    header: Vec<String>,
    rows: Vec<(usize, Vec<String>)>,
}

impl Table {
    /// Reads the table at `path`.
    pub fn read(path: &Path) -> Result<Table> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Table::parse(path, &text)
    }

    /// Parses table text; `path` is used in messages only.
    pub fn parse(path: &Path, text: &str) -> Result<Table> {
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let Some((_, head)) = lines.next() else {
            return Err(Error::Parse {
                path: path.to_path_buf(),
                line: 1,
                msg: "empty file, expected a header line".into(),
            });
        };
        let header: Vec<String> = head.split(',').map(|s| s.trim().to_string()).collect();
        let mut rows = Vec::new();
        for (i, l) in lines {
            let f: Vec<String> = l.split(',').map(|s| s.trim().to_string()).collect();
            if f.len() != header.len() {
                return Err(Error::Parse {
                    path: path.to_path_buf(),
                    line: i + 1,
                    msg: format!("{} fields, the header has {}", f.len(), header.len()),
                });
            }
            rows.push((i + 1, f));
        }
        Ok(Table {
            path: path.to_path_buf(),
            header,
            rows,
        })
    }

    /// The file the table was read from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The header's column names.
    pub fn header(&self) -> &[String] {
        &self.header
    }

    /// Number of data rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// True without data rows.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// True if the header has column `name`.
    pub fn has(&self, name: &str) -> bool {
        self.header.iter().any(|h| h == name)
    }

    /// The column `name`, parsed; a missing column or a malformed value is an error naming the
    /// file and line.
    pub fn column<T: std::str::FromStr>(&self, name: &str) -> Result<Vec<T>> {
        self.optional(name)?.ok_or_else(|| Error::Parse {
            path: self.path.clone(),
            line: 1,
            msg: format!("missing column `{name}`"),
        })
    }

    /// The column `name`, parsed, or None when the header lacks it (an optional column, such
    /// as one a later jamflow added).
    pub fn optional<T: std::str::FromStr>(&self, name: &str) -> Result<Option<Vec<T>>> {
        let Some(c) = self.header.iter().position(|h| h == name) else {
            return Ok(None);
        };
        self.rows
            .iter()
            .map(|(line, r)| {
                r[c].parse().map_err(|_| Error::Parse {
                    path: self.path.clone(),
                    line: *line,
                    msg: format!("column `{name}`: `{}` is not a valid value", r[c]),
                })
            })
            .collect::<Result<Vec<T>>>()
            .map(Some)
    }

    /// Raw fields of data row `k`, with its line number.
    pub fn row(&self, k: usize) -> (usize, &[String]) {
        let (line, r) = &self.rows[k];
        (*line, r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Rec {
        n: u64,
        x: f64,
        ok: bool,
    }

    static REC: Schema<Rec> = Schema {
        columns: &[
            Column {
                name: "n",
                value: |r| Value::Int(r.n),
            },
            Column {
                name: "x",
                value: |r| Value::Real(r.x),
            },
            Column {
                name: "ok",
                value: |r| Value::Flag(r.ok),
            },
        ],
    };

    #[test]
    fn one_column_list_writes_and_reads_a_table_back_to_the_bit() {
        let rows = [
            Rec {
                n: 3,
                x: 0.1 + 0.2,
                ok: true,
            },
            Rec {
                n: 4,
                x: -1.5e-300,
                ok: false,
            },
        ];
        let text = REC.text(&rows);
        assert!(text.starts_with("n,x,ok\n3,"));
        let t = Table::parse(Path::new("t.csv"), &text).unwrap();
        assert_eq!(t.column::<u64>("n").unwrap(), vec![3, 4]);
        assert_eq!(t.column::<f64>("x").unwrap(), vec![0.1 + 0.2, -1.5e-300]);
        assert_eq!(t.column::<u8>("ok").unwrap(), vec![1, 0]);
        assert!(t.optional::<f64>("y").unwrap().is_none());
        let e = t.column::<f64>("y").unwrap_err().to_string();
        assert!(e.contains("t.csv:1") && e.contains("`y`"), "{e}");
    }

    #[test]
    fn ragged_rows_and_bad_values_name_their_line() {
        let e = Table::parse(Path::new("t.csv"), "a,b\n1,2\n3\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("t.csv:3") && e.contains("1 fields"), "{e}");
        let t = Table::parse(Path::new("t.csv"), "a,b\n1,2\n\nx,4\n").unwrap();
        let e = t.column::<f64>("a").unwrap_err().to_string();
        assert!(e.contains("t.csv:4") && e.contains("`x`"), "{e}");
        let e = Table::parse(Path::new("t.csv"), "")
            .unwrap_err()
            .to_string();
        assert!(e.contains("t.csv:1"), "{e}");
    }
}
