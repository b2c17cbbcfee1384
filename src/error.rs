//! The library's one error type.

use std::path::PathBuf;

/// Everything that can go wrong in sgcloth that is not a broken invariant.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A file was read but its content is not acceptable (corrupt, wrong size, bad values).
    #[error("{path}: {message}")]
    BadFile { path: PathBuf, message: String },
    /// A parameter given by the user is out of its valid range.
    #[error("invalid parameter {name} = {value}: {message}")]
    BadParameter {
        name: String,
        value: String,
        message: String,
    },
    /// No usable Vulkan device, or a Vulkan call failed.
    #[error("Vulkan: {0}")]
    Vulkan(String),
    /// A GPU memory allocation failed; names the resource.
    #[error("GPU allocation of '{name}' failed: {source}")]
    Allocation {
        name: String,
        source: gpu_allocator::AllocationError,
    },
}

/// Result with the library's error.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// A bad-parameter error.
    pub fn param(name: &str, value: impl std::fmt::Display, message: impl Into<String>) -> Self {
        Error::BadParameter {
            name: name.to_string(),
            value: value.to_string(),
            message: message.into(),
        }
    }

    /// A bad-file error.
    pub fn file(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::BadFile {
            path: path.into(),
            message: message.into(),
        }
    }

    /// An I/O error on a path.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

impl From<ash::vk::Result> for Error {
    fn from(r: ash::vk::Result) -> Self {
        Error::Vulkan(format!("{r:?}"))
    }
}
