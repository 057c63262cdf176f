//! Reading JSON input into validated values. Every error names the file, the record (case id or
//! image index) and the field path, and says what was found and what was expected.

use nalgebra::{Matrix3, Matrix4, Rotation3, Vector3};
use posebench_core::{AxisSymmetry, SymLabel, SymmetryGroup, check_rotation};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Bad input: fatal for the job that read it (exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not JSON.
    #[error("{path}: malformed JSON at line {line}, column {column}: {message}")]
    Json {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What serde_json said.
        message: String,
    },
    /// A field has a bad value.
    #[error("{path}: {record}: field `{field}`: {problem}")]
    Field {
        /// The file.
        path: PathBuf,
        /// Which record, e.g. `case 12` or `images[3]`.
        record: String,
        /// The field path, e.g. `pred.R`.
        field: String,
        /// What is wrong, with the value found.
        problem: String,
    },
}

/// Reads and parses a JSON file.
pub fn read_json(path: &Path) -> Result<Value, InputError> {
    let text =
        std::fs::read_to_string(path).map_err(|source| InputError::Io { path: path.to_owned(), source })?;
    serde_json::from_str(&text).map_err(|e| {
        let mut message = e.to_string();
        if let Some(cut) = message.find(" at line ") {
            message.truncate(cut);
        }
        if text.contains("NaN") || text.contains("Infinity") {
            message.push_str(" (JSON has no NaN or Infinity: every number must be finite)");
        }
        InputError::Json { path: path.to_owned(), line: e.line(), column: e.column(), message }
    })
}

/// A cursor on one record of a file, for field errors with full context.
#[derive(Clone, Copy)]
pub struct Record<'a> {
    /// The file.
    pub path: &'a Path,
    /// The record's name in messages.
    pub name: &'a str,
}

fn describe(v: &Value) -> String {
    let s = v.to_string();
    if s.len() > 80 { format!("{}…", &s[..77]) } else { s }
}

impl Record<'_> {
    /// A field error.
    pub fn error(&self, field: &str, problem: impl Into<String>) -> InputError {
        InputError::Field {
            path: self.path.to_owned(),
            record: self.name.to_owned(),
            field: field.to_owned(),
            problem: problem.into(),
        }
    }

    /// `obj[key]`, which must exist.
    pub fn get<'v>(&self, obj: &'v Value, key: &str, field: &str) -> Result<&'v Value, InputError> {
        obj.get(key).ok_or_else(|| self.error(field, "missing"))
    }

    /// A finite number.
    pub fn number(&self, v: &Value, field: &str) -> Result<f64, InputError> {
        match v.as_f64() {
            Some(x) if x.is_finite() => Ok(x),
            _ => Err(self.error(field, format!("expected a finite number, found {}", describe(v)))),
        }
    }

    /// An array of exactly `n` finite numbers.
    pub fn numbers(&self, v: &Value, n: usize, field: &str) -> Result<Vec<f64>, InputError> {
        let arr = v.as_array().filter(|a| a.len() == n).ok_or_else(|| {
            self.error(field, format!("expected an array of {n} numbers, found {}", describe(v)))
        })?;
        arr.iter().enumerate().map(|(i, x)| self.number(x, &format!("{field}[{i}]"))).collect()
    }

    /// A 3-vector.
    pub fn vec3(&self, v: &Value, field: &str) -> Result<Vector3<f64>, InputError> {
        let n = self.numbers(v, 3, field)?;
        Ok(Vector3::new(n[0], n[1], n[2]))
    }

    /// Full box side lengths in metres: positive.
    pub fn size(&self, v: &Value, field: &str) -> Result<Vector3<f64>, InputError> {
        let s = self.vec3(v, field)?;
        for k in 0..3 {
            if s[k] <= 0.0 {
                return Err(self
                    .error(&format!("{field}[{k}]"), format!("box side must be positive, found {}", s[k])));
            }
        }
        Ok(s)
    }

    /// A row-major matrix of `rows` × `cols` finite numbers.
    pub fn matrix(
        &self,
        v: &Value,
        rows: usize,
        cols: usize,
        field: &str,
    ) -> Result<Vec<Vec<f64>>, InputError> {
        let arr = v.as_array().filter(|a| a.len() == rows).ok_or_else(|| {
            self.error(field, format!("expected {rows} rows of {cols} numbers, found {}", describe(v)))
        })?;
        arr.iter().enumerate().map(|(i, row)| self.numbers(row, cols, &format!("{field}[{i}]"))).collect()
    }

    /// A 3×3 rotation (row-major), checked to be orthonormal with determinant 1 within 1e-6.
    pub fn rotation(&self, v: &Value, field: &str) -> Result<Rotation3<f64>, InputError> {
        let m = self.matrix(v, 3, 3, field)?;
        let m = Matrix3::from_fn(|i, j| m[i][j]);
        check_rotation(&m).map_err(|e| self.error(field, format!("not a rotation matrix: {e}")))
    }

    /// A 4×4 rigid-with-scale transform whose last row is exactly [0, 0, 0, 1].
    pub fn affine(&self, v: &Value, field: &str) -> Result<Matrix4<f64>, InputError> {
        let m = self.matrix(v, 4, 4, field)?;
        let m = Matrix4::from_fn(|i, j| m[i][j]);
        if m.row(3).iter().copied().ne([0.0, 0.0, 0.0, 1.0]) {
            return Err(self.error(
                field,
                format!("last row must be [0, 0, 0, 1], found {:?}", m.row(3).iter().collect::<Vec<_>>()),
            ));
        }
        let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
        let scale = r.determinant().cbrt();
        if scale.is_nan() || scale <= 0.0 {
            return Err(self.error(
                field,
                format!("rotation block has determinant {} (must be positive)", r.determinant()),
            ));
        }
        check_rotation(&(r / scale))
            .map_err(|e| self.error(field, format!("rotation block is not a scaled rotation: {e}")))?;
        Ok(m)
    }

    /// A symmetry label: the cutoop `{any, x, y, z}` object, or one of the 19 group names.
    pub fn sym_label(&self, v: &Value, field: &str) -> Result<SymLabel, InputError> {
        if let Some(name) = v.as_str() {
            return name
                .parse::<SymmetryGroup>()
                .map(SymmetryGroup::canonical_label)
                .map_err(|e| self.error(field, e.to_string()));
        }
        let obj = v.as_object().ok_or_else(|| {
            self.error(field, format!("expected {{any, x, y, z}} or a symmetry name, found {}", describe(v)))
        })?;
        for key in obj.keys() {
            if !["any", "x", "y", "z"].contains(&key.as_str()) {
                return Err(self.error(&format!("{field}.{key}"), "unknown key; allowed: any, x, y, z"));
            }
        }
        let any = match obj.get("any") {
            None => false,
            Some(Value::Bool(b)) => *b,
            Some(other) => {
                return Err(self.error(
                    &format!("{field}.any"),
                    format!("expected true or false, found {}", describe(other)),
                ));
            }
        };
        let tag = |axis: &str| -> Result<AxisSymmetry, InputError> {
            let f = format!("{field}.{axis}");
            match obj.get(axis) {
                None => Ok(AxisSymmetry::None),
                Some(Value::String(s)) => match s.as_str() {
                    "none" => Ok(AxisSymmetry::None),
                    "any" => Ok(AxisSymmetry::Any),
                    "half" => Ok(AxisSymmetry::Half),
                    "quarter" => Ok(AxisSymmetry::Quarter),
                    other => Err(self.error(
                        &f,
                        format!("unknown symmetry tag {other:?}; allowed: none, any, half, quarter"),
                    )),
                },
                Some(other) => {
                    Err(self.error(&f, format!("expected a tag string, found {}", describe(other))))
                }
            }
        };
        Ok(SymLabel { any, x: tag("x")?, y: tag("y")?, z: tag("z")? })
    }
}
