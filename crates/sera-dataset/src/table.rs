//! A column-oriented table of samples: what the generator produces and every file format
//! reads and writes. Columns are typed; the schema (names and order) is fixed by
//! [`crate::schema`].

use serde::{Deserialize, Serialize};

/// Data of one column.
#[derive(Debug, Clone, PartialEq)]
pub enum ColumnData {
    /// 64-bit integers.
    I64(Vec<i64>),
    /// 32-bit integers.
    I32(Vec<i32>),
    /// Doubles.
    F64(Vec<f64>),
    /// Booleans.
    Bool(Vec<bool>),
    /// UTF-8 strings.
    Str(Vec<String>),
}

/// The type of a column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ColumnType {
    /// `int64`.
    I64,
    /// `int32`.
    I32,
    /// `float64`.
    F64,
    /// `bool`.
    Bool,
    /// `string`.
    Str,
}

impl ColumnData {
    /// Number of rows.
    pub fn len(&self) -> usize {
        match self {
            ColumnData::I64(v) => v.len(),
            ColumnData::I32(v) => v.len(),
            ColumnData::F64(v) => v.len(),
            ColumnData::Bool(v) => v.len(),
            ColumnData::Str(v) => v.len(),
        }
    }

    /// `true` when empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The column's type.
    pub fn kind(&self) -> ColumnType {
        match self {
            ColumnData::I64(_) => ColumnType::I64,
            ColumnData::I32(_) => ColumnType::I32,
            ColumnData::F64(_) => ColumnType::F64,
            ColumnData::Bool(_) => ColumnType::Bool,
            ColumnData::Str(_) => ColumnType::Str,
        }
    }

    /// An empty column of `kind`.
    pub fn empty(kind: ColumnType) -> Self {
        match kind {
            ColumnType::I64 => ColumnData::I64(Vec::new()),
            ColumnType::I32 => ColumnData::I32(Vec::new()),
            ColumnType::F64 => ColumnData::F64(Vec::new()),
            ColumnType::Bool => ColumnData::Bool(Vec::new()),
            ColumnType::Str => ColumnData::Str(Vec::new()),
        }
    }

    /// Appends `other` (same type) to `self`.
    pub(crate) fn extend(&mut self, other: &ColumnData) {
        match (self, other) {
            (ColumnData::I64(a), ColumnData::I64(b)) => a.extend_from_slice(b),
            (ColumnData::I32(a), ColumnData::I32(b)) => a.extend_from_slice(b),
            (ColumnData::F64(a), ColumnData::F64(b)) => a.extend_from_slice(b),
            (ColumnData::Bool(a), ColumnData::Bool(b)) => a.extend_from_slice(b),
            (ColumnData::Str(a), ColumnData::Str(b)) => a.extend_from_slice(b),
            _ => debug_assert!(false, "column type mismatch"),
        }
    }

    /// Keeps the first `n` rows.
    pub(crate) fn truncate(&mut self, n: usize) {
        match self {
            ColumnData::I64(v) => v.truncate(n),
            ColumnData::I32(v) => v.truncate(n),
            ColumnData::F64(v) => v.truncate(n),
            ColumnData::Bool(v) => v.truncate(n),
            ColumnData::Str(v) => v.truncate(n),
        }
    }
}

/// A named column.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Column name.
    pub name: String,
    /// Its data.
    pub data: ColumnData,
}

/// Columns of equal length.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    /// The columns, in schema order.
    pub columns: Vec<Column>,
}

impl Table {
    /// Rows (0 for a table without columns).
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, |c| c.data.len())
    }

    /// A column by name.
    pub fn column(&self, name: &str) -> Option<&ColumnData> {
        self.columns
            .iter()
            .find(|c| c.name == name)
            .map(|c| &c.data)
    }

    /// A `float64` column by name.
    pub fn f64s(&self, name: &str) -> Option<&[f64]> {
        match self.column(name)? {
            ColumnData::F64(v) => Some(v),
            _ => None,
        }
    }

    /// An `int32` column by name.
    pub fn i32s(&self, name: &str) -> Option<&[i32]> {
        match self.column(name)? {
            ColumnData::I32(v) => Some(v),
            _ => None,
        }
    }

    /// An `int64` column by name.
    pub fn i64s(&self, name: &str) -> Option<&[i64]> {
        match self.column(name)? {
            ColumnData::I64(v) => Some(v),
            _ => None,
        }
    }

    /// A string column by name.
    pub fn strs(&self, name: &str) -> Option<&[String]> {
        match self.column(name)? {
            ColumnData::Str(v) => Some(v),
            _ => None,
        }
    }

    /// A boolean column by name.
    pub fn bools(&self, name: &str) -> Option<&[bool]> {
        match self.column(name)? {
            ColumnData::Bool(v) => Some(v),
            _ => None,
        }
    }

    /// Appends the rows of `other` (same schema).
    pub fn append(&mut self, other: &Table) {
        if self.columns.is_empty() {
            *self = other.clone();
            return;
        }
        for (a, b) in self.columns.iter_mut().zip(&other.columns) {
            a.data.extend(&b.data);
        }
    }

    /// Keeps the first `n` rows.
    pub fn truncate(&mut self, n: usize) {
        for c in &mut self.columns {
            c.data.truncate(n);
        }
    }
}
