//! Reading the sim's TOML files (`--vehicle`, `--scenario`): one error type that names the
//! file, and the line and column of a syntax error or unknown key.

use std::path::{Path, PathBuf};

/// Why a sim file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The file cannot be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// Not valid TOML for the type, at a place in the file.
    #[error("{}:{line}:{column}: {message}", path.display())]
    At {
        /// The file.
        path: PathBuf,
        /// Line, from 1.
        line: usize,
        /// Column, from 1.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// Not valid TOML for the type, at no particular place.
    #[error("{}: {message}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Valid TOML with a value out of range.
    #[error("{}: {source}", path.display())]
    Scenario {
        /// The file.
        path: PathBuf,
        /// The value and its range.
        #[source]
        source: super::scenario::ScenarioError,
    },
}

/// Reads `path` as TOML into a `T`.
///
/// # Errors
/// The file cannot be read, or is not a valid `T` (the error names the line).
pub fn read_toml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, FileError> {
    let text = std::fs::read_to_string(path).map_err(|source| FileError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    toml::from_str(&text).map_err(|e| {
        let message = e.message().trim().to_string();
        match e.span() {
            Some(r) => {
                let (line, column) = crate::text::line_col(&text, r.start);
                FileError::At {
                    path: path.to_path_buf(),
                    line,
                    column,
                    message,
                }
            }
            None => FileError::Invalid {
                path: path.to_path_buf(),
                message,
            },
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::VehicleParams;

    #[test]
    fn errors_name_the_file_and_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("v.toml");
        let e = read_toml::<VehicleParams>(&p).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("cannot read {}: ", p.display())),
            "{e}"
        );
        std::fs::write(&p, "mass = 1.5\nmas = 2.0\n").unwrap();
        let e = read_toml::<VehicleParams>(&p).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("{}:2:1: unknown field `mas`", p.display())),
            "{e}"
        );
        std::fs::write(&p, "mass = 2.0\n").unwrap();
        assert_eq!(read_toml::<VehicleParams>(&p).unwrap().mass, 2.0);
    }
}
