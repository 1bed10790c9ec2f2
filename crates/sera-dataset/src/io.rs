//! Dataset files: Parquet (default) and CSV, both opened directly by pandas and polars.
//!
//! Parquet files have one required column per schema entry (`INT64`, `INT32`, `DOUBLE`,
//! `BOOLEAN`, UTF-8 `BYTE_ARRAY`), Snappy compression and one row group per generation
//! chunk, so a merged set of shards is byte-identical to a single run. CSV files have a
//! header row and floats written in their shortest round-trip form.

use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::Path;
use std::sync::Arc;

use parquet::basic::Compression;
use parquet::column::reader::ColumnReader;
use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, Int32Type, Int64Type};
use parquet::file::properties::WriterProperties;
use parquet::file::reader::{FileReader, SerializedFileReader};
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::parser::parse_message_type;
use serde::{Deserialize, Serialize};

use crate::error::{io, DatasetError, Result};
use crate::table::{Column, ColumnData, ColumnType, Table};

/// File format of a dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    /// Apache Parquet.
    Parquet,
    /// Comma-separated values with a header row.
    Csv,
}

impl Format {
    /// File extension.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Parquet => "parquet",
            Format::Csv => "csv",
        }
    }
}

fn pq_err(path: &Path) -> impl FnOnce(parquet::errors::ParquetError) -> DatasetError + '_ {
    move |e| DatasetError::Parquet {
        path: path.to_owned(),
        message: e.to_string(),
    }
}

/// Writes tables to one file, streaming: each table becomes one Parquet row group.
#[derive(Debug)]
pub enum TableWriter {
    /// A Parquet writer.
    Parquet(Box<SerializedFileWriter<File>>, std::path::PathBuf),
    /// A CSV writer.
    Csv(BufWriter<File>, std::path::PathBuf),
}

impl TableWriter {
    /// Creates `path` for tables of `schema`.
    ///
    /// # Errors
    /// I/O and encoding errors naming the file.
    pub fn create(path: &Path, format: Format, schema: &[(String, ColumnType)]) -> Result<Self> {
        let file = File::create(path).map_err(io(path))?;
        match format {
            Format::Parquet => {
                let fields: String = schema
                    .iter()
                    .map(|(name, kind)| {
                        let t = match kind {
                            ColumnType::I64 => "INT64",
                            ColumnType::I32 => "INT32",
                            ColumnType::F64 => "DOUBLE",
                            ColumnType::Bool => "BOOLEAN",
                            ColumnType::Str => "BYTE_ARRAY",
                        };
                        let logical = if *kind == ColumnType::Str {
                            " (UTF8)"
                        } else {
                            ""
                        };
                        format!("REQUIRED {t} {name}{logical}; ")
                    })
                    .collect();
                let message = parse_message_type(&format!("message sample {{ {fields}}}"))
                    .map_err(pq_err(path))?;
                let props = WriterProperties::builder()
                    .set_compression(Compression::SNAPPY)
                    .set_created_by(format!("sera {}", env!("CARGO_PKG_VERSION")))
                    .build();
                let w = SerializedFileWriter::new(file, Arc::new(message), Arc::new(props))
                    .map_err(pq_err(path))?;
                Ok(TableWriter::Parquet(Box::new(w), path.to_owned()))
            }
            Format::Csv => {
                let mut w = BufWriter::new(file);
                let header: Vec<&str> = schema.iter().map(|(n, _)| n.as_str()).collect();
                writeln!(w, "{}", header.join(",")).map_err(io(path))?;
                Ok(TableWriter::Csv(w, path.to_owned()))
            }
        }
    }

    /// Appends a table (one row group).
    ///
    /// # Errors
    /// I/O and encoding errors naming the file.
    pub fn write(&mut self, t: &Table) -> Result<()> {
        match self {
            TableWriter::Parquet(w, path) => {
                let path = path.clone();
                let mut rg = w.next_row_group().map_err(pq_err(&path))?;
                for col in &t.columns {
                    let mut cw = rg.next_column().map_err(pq_err(&path))?.ok_or_else(|| {
                        DatasetError::Format {
                            path: path.clone(),
                            message: format!("column '{}' is not in the file's schema", col.name),
                        }
                    })?;
                    let r = match &col.data {
                        ColumnData::F64(v) => cw.typed::<DoubleType>().write_batch(v, None, None),
                        ColumnData::I64(v) => cw.typed::<Int64Type>().write_batch(v, None, None),
                        ColumnData::I32(v) => cw.typed::<Int32Type>().write_batch(v, None, None),
                        ColumnData::Bool(v) => cw.typed::<BoolType>().write_batch(v, None, None),
                        ColumnData::Str(v) => {
                            let b: Vec<ByteArray> =
                                v.iter().map(|s| ByteArray::from(s.as_str())).collect();
                            cw.typed::<ByteArrayType>().write_batch(&b, None, None)
                        }
                    };
                    r.map_err(pq_err(&path))?;
                    cw.close().map_err(pq_err(&path))?;
                }
                rg.close().map_err(pq_err(&path))?;
                Ok(())
            }
            TableWriter::Csv(w, path) => {
                let mut line = String::new();
                for row in 0..t.rows() {
                    line.clear();
                    for (i, col) in t.columns.iter().enumerate() {
                        if i > 0 {
                            line.push(',');
                        }
                        use std::fmt::Write as _;
                        let _ = match &col.data {
                            ColumnData::F64(v) => write!(line, "{}", v[row]),
                            ColumnData::I64(v) => write!(line, "{}", v[row]),
                            ColumnData::I32(v) => write!(line, "{}", v[row]),
                            ColumnData::Bool(v) => write!(line, "{}", v[row]),
                            ColumnData::Str(v) => {
                                let s = &v[row];
                                if s.contains([',', '"', '\n']) {
                                    write!(line, "\"{}\"", s.replace('"', "\"\""))
                                } else {
                                    write!(line, "{s}")
                                }
                            }
                        };
                    }
                    line.push('\n');
                    w.write_all(line.as_bytes()).map_err(io(path))?;
                }
                Ok(())
            }
        }
    }

    /// Finishes the file.
    ///
    /// # Errors
    /// I/O and encoding errors naming the file.
    pub fn finish(self) -> Result<()> {
        match self {
            TableWriter::Parquet(w, path) => {
                w.close().map_err(pq_err(&path))?;
                Ok(())
            }
            TableWriter::Csv(mut w, path) => {
                w.flush().map_err(io(&path))?;
                w.into_inner()
                    .map_err(|e| DatasetError::Io {
                        path: path.clone(),
                        source: e.into_error(),
                    })?
                    .sync_all()
                    .map_err(io(&path))
            }
        }
    }
}

/// Writes one table to a file.
///
/// # Errors
/// As [`TableWriter`].
pub fn write_table(path: &Path, format: Format, t: &Table) -> Result<()> {
    let schema: Vec<(String, ColumnType)> = t
        .columns
        .iter()
        .map(|c| (c.name.clone(), c.data.kind()))
        .collect();
    let mut w = TableWriter::create(path, format, &schema)?;
    w.write(t)?;
    w.finish()
}

/// Reads every value of a required column chunk into `v`.
/// Reads `$rows` records of a column into `$v`; an optional column (as pandas writes them)
/// is read with its definition levels, and a null in it is an error naming the column.
macro_rules! read_values {
    ($r:ident, $v:ident, $rows:expr, $path:expr, $optional:expr, $name:expr) => {
        let mut defs: Vec<i16> = Vec::new();
        let mut records = 0;
        while records < $rows {
            let (n, _, _) = $r
                .read_records(
                    $rows - records,
                    if $optional { Some(&mut defs) } else { None },
                    None,
                    &mut $v,
                )
                .map_err(pq_err($path))?;
            if n == 0 {
                break;
            }
            records += n;
        }
        if let Some(i) = defs.iter().position(|&d| d == 0) {
            return Err(DatasetError::Format {
                path: $path.to_owned(),
                message: format!(
                    "column '{}' row {i} is null: every column of a sera dataset needs a value in every row",
                    $name
                ),
            });
        }
    };
}

thread_local! {
    /// Set while this thread reads a Parquet file: a panic then is the reader's, reported
    /// as an error, and not printed.
    static IN_PARQUET: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Wraps the process's panic hook (once) so that the Parquet reader's panics, caught and
/// turned into errors by [`read_tables`], print nothing; every other panic prints as before.
fn quiet_parquet_panics() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !IN_PARQUET.with(|q| q.get()) {
                previous(info);
            }
        }));
    });
}

/// The Parquet half of [`read_tables`] (which catches the reader's panics).
fn read_parquet(
    path: &Path,
    schema: &[(String, ColumnType)],
    each: &mut dyn FnMut(Table) -> Result<()>,
) -> Result<()> {
    let file = File::open(path).map_err(io(path))?;
    let reader = SerializedFileReader::new(file).map_err(pq_err(path))?;
    let descr = reader.metadata().file_metadata().schema_descr_ptr();
    let names: Vec<String> = (0..descr.num_columns())
        .map(|i| descr.column(i).name().to_owned())
        .collect();
    let index = column_positions(path, schema, &names, "")?;
    for g in 0..reader.num_row_groups() {
        let rg = reader.get_row_group(g).map_err(pq_err(path))?;
        let rows = rg.metadata().num_rows() as usize;
        let mut columns = Vec::with_capacity(schema.len());
        for ((name, kind), &ci) in schema.iter().zip(&index) {
            let reader = rg.get_column_reader(ci).map_err(pq_err(path))?;
            let optional = descr.column(ci).max_def_level() > 0;
            let wrong = || DatasetError::Format {
                path: path.to_owned(),
                message: format!("column '{name}' is not of type {kind:?}"),
            };
            let data = match (reader, kind) {
                (ColumnReader::DoubleColumnReader(mut r), ColumnType::F64) => {
                    let mut v = Vec::with_capacity(rows);
                    read_values!(r, v, rows, path, optional, name);
                    ColumnData::F64(v)
                }
                (ColumnReader::Int64ColumnReader(mut r), ColumnType::I64) => {
                    let mut v = Vec::with_capacity(rows);
                    read_values!(r, v, rows, path, optional, name);
                    ColumnData::I64(v)
                }
                (ColumnReader::Int32ColumnReader(mut r), ColumnType::I32) => {
                    let mut v = Vec::with_capacity(rows);
                    read_values!(r, v, rows, path, optional, name);
                    ColumnData::I32(v)
                }
                (ColumnReader::BoolColumnReader(mut r), ColumnType::Bool) => {
                    let mut v = Vec::with_capacity(rows);
                    read_values!(r, v, rows, path, optional, name);
                    ColumnData::Bool(v)
                }
                (ColumnReader::ByteArrayColumnReader(mut r), ColumnType::Str) => {
                    let mut v: Vec<ByteArray> = Vec::with_capacity(rows);
                    read_values!(r, v, rows, path, optional, name);
                    ColumnData::Str(
                        v.iter()
                            .map(|b| String::from_utf8_lossy(b.data()).into_owned())
                            .collect(),
                    )
                }
                _ => return Err(wrong()),
            };
            if data.len() != rows {
                return Err(DatasetError::Format {
                    path: path.to_owned(),
                    message: format!(
                        "column '{name}' of row group {g} has {} values for {rows} rows: {} null or missing (every column needs a value in every row)",
                        data.len(),
                        rows.saturating_sub(data.len())
                    ),
                });
            }
            columns.push(Column {
                name: name.clone(),
                data,
            });
        }
        each(Table { columns })?;
    }
    Ok(())
}

/// Reads a file, calling `each` with every row group (Parquet) or with blocks of up to
/// `block_rows` rows (CSV), checked against `schema`.
///
/// # Errors
/// I/O errors, a column missing or of another type, a value that does not parse (CSV,
/// naming line and column).
pub fn read_tables(
    path: &Path,
    format: Format,
    schema: &[(String, ColumnType)],
    block_rows: usize,
    mut each: impl FnMut(Table) -> Result<()>,
) -> Result<()> {
    match format {
        Format::Parquet => {
            // The Parquet reader panics on some malformed files (found by fuzzing: negative
            // column offsets, missing dictionaries, indices past a page): a file a user gives
            // is an error naming it, never a crash.
            let each = &mut each;
            quiet_parquet_panics();
            IN_PARQUET.with(|q| q.set(true));
            let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                read_parquet(path, schema, each)
            }));
            IN_PARQUET.with(|q| q.set(false));
            result.unwrap_or_else(|payload| {
                let why = payload
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| payload.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "unknown".into());
                Err(DatasetError::Format {
                    path: path.to_owned(),
                    message: format!("malformed Parquet file (the reader failed: {why})"),
                })
            })
        }
        Format::Csv => {
            let file = File::open(path).map_err(io(path))?;
            let mut lines = BufReader::new(file).lines();
            let header = match lines.next() {
                Some(h) => h.map_err(io(path))?,
                None => {
                    return Err(DatasetError::Format {
                        path: path.to_owned(),
                        message: "empty file (no header row)".into(),
                    })
                }
            };
            let names: Vec<&str> = header.split(',').collect();
            let index = column_positions(path, schema, &names, " from the header")?;
            let new_block = || Table {
                columns: schema
                    .iter()
                    .map(|(n, k)| Column {
                        name: n.clone(),
                        data: ColumnData::empty(*k),
                    })
                    .collect(),
            };
            let mut block = new_block();
            for (lineno, line) in lines.enumerate() {
                let line = line.map_err(io(path))?;
                let fields = split_csv(&line);
                for ((col, (name, _)), &ci) in block.columns.iter_mut().zip(schema).zip(&index) {
                    let raw = fields.get(ci).map(String::as_str).unwrap_or("");
                    let bad = || DatasetError::Format {
                        path: path.to_owned(),
                        message: format!(
                            "line {}: column '{name}': cannot parse '{raw}'",
                            lineno + 2
                        ),
                    };
                    match &mut col.data {
                        ColumnData::F64(v) => v.push(raw.parse().map_err(|_| bad())?),
                        ColumnData::I64(v) => v.push(raw.parse().map_err(|_| bad())?),
                        ColumnData::I32(v) => v.push(raw.parse().map_err(|_| bad())?),
                        ColumnData::Bool(v) => v.push(raw.parse().map_err(|_| bad())?),
                        ColumnData::Str(v) => v.push(raw.to_owned()),
                    }
                }
                if block.rows() >= block_rows {
                    each(std::mem::replace(&mut block, new_block()))?;
                }
            }
            if block.rows() > 0 {
                each(block)?;
            }
            Ok(())
        }
    }
}

/// Where each schema column stands among a file's column `names`; a missing one is an error
/// naming it (`where_` completes the message, e.g. " from the header").
fn column_positions<S: AsRef<str>>(
    path: &Path,
    schema: &[(String, ColumnType)],
    names: &[S],
    where_: &str,
) -> Result<Vec<usize>> {
    schema
        .iter()
        .map(|(n, _)| {
            names
                .iter()
                .position(|m| m.as_ref() == n)
                .ok_or_else(|| DatasetError::Format {
                    path: path.to_owned(),
                    message: format!("column '{n}' is missing{where_}"),
                })
        })
        .collect()
}

fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// Reads a whole file into one table.
///
/// # Errors
/// As [`read_tables`].
pub fn read_table(path: &Path, format: Format, schema: &[(String, ColumnType)]) -> Result<Table> {
    let mut all = Table::default();
    read_tables(path, format, schema, 65_536, |t| {
        all.append(&t);
        Ok(())
    })?;
    if all.columns.is_empty() {
        all.columns = schema
            .iter()
            .map(|(n, k)| Column {
                name: n.clone(),
                data: ColumnData::empty(*k),
            })
            .collect();
    }
    Ok(all)
}
