//! The library's one error type.

use std::path::PathBuf;

/// Everything that can go wrong in sgcloth that is not a broken invariant.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be opened, read or written. The OS error is part of the message,
    /// not a `source()`, so that a report of the error chain names it once.
    #[error("{}: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        error: std::io::Error,
    },
    /// A file was read but its content is not acceptable (corrupt, wrong size, bad values).
    #[error("{path}: {message}")]
    BadFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with its content.
        message: String,
    },
    /// A text file (a scene) was read but a value at a known line is not acceptable;
    /// displayed as compilers print locations: `file.toml:LINE: key: message`, or
    /// `file.toml:LINE: message` when no key applies (`key` empty).
    #[error("{}:{line}: {}{message}", path.display(), key_prefix(key))]
    BadFileAt {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// The key as a dotted path (`object[1].fabric.eta`), or empty.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A parameter given by the user is out of its valid range.
    #[error("invalid parameter {name} = {value}: {message}")]
    BadParameter {
        /// The parameter.
        name: String,
        /// Its value as given.
        value: String,
        /// What is wrong, and the valid range.
        message: String,
    },
    /// A request that cannot be done as given (options that conflict, or one out of its
    /// range); the message names the option and its value.
    #[error("{0}")]
    Usage(String),
    /// A computation produced a value that is not finite (a frame, a fit); the message
    /// names the stage. Nothing is written or cached from it.
    #[error("{0}")]
    NotFinite(String),
    /// No usable Vulkan device, or a Vulkan call failed.
    #[error("Vulkan: {0}")]
    Vulkan(String),
    /// A shader's SPIR-V does not have the interface the code expects (reflection found
    /// something it cannot map, or a specialization does not fit it): an internal error.
    #[error("internal error: shader {shader}: {message}")]
    Shader {
        /// The shader.
        shader: String,
        /// What does not fit.
        message: String,
    },
    /// A GPU memory allocation failed; names the resource (the allocator's error in the
    /// message, not a `source()`, as for [`Error::Io`]).
    #[error("GPU allocation of '{name}' failed: {error}")]
    Allocation {
        /// The resource.
        name: String,
        /// The allocator's error.
        error: gpu_allocator::AllocationError,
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

    /// A usage error: `message` names the option and its value.
    pub fn usage(message: impl Into<String>) -> Self {
        Error::Usage(message.into())
    }

    /// A bad-file error.
    pub fn file(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::BadFile {
            path: path.into(),
            message: message.into(),
        }
    }

    /// A bad-file error at `line` of `path`, about `key` (empty: none).
    pub fn file_at(
        path: impl Into<PathBuf>,
        line: usize,
        key: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Error::BadFileAt {
            path: path.into(),
            line,
            key: key.into(),
            message: message.into(),
        }
    }

    /// An I/O error on a path.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            error: source,
        }
    }
}

/// A number as a message shows it: to f32's digits (a value converted from degrees and back
/// shows as given), in exponent form outside `[1e-4, 1e6)`.
pub fn show_number(x: f64) -> String {
    let short = x.abs() <= f32::MAX as f64;
    let exponent = x.is_finite() && x != 0.0 && !(1e-4..1e6).contains(&x.abs());
    match (short, exponent) {
        (true, true) => format!("{:e}", x as f32),
        (true, false) => format!("{}", x as f32),
        (false, _) => format!("{x:e}"),
    }
}

/// `key: ` before the message of [`Error::BadFileAt`], nothing without a key.
fn key_prefix(key: &str) -> String {
    if key.is_empty() {
        String::new()
    } else {
        format!("{key}: ")
    }
}

impl From<ash::vk::Result> for Error {
    fn from(r: ash::vk::Result) -> Self {
        Error::Vulkan(format!("{r:?}"))
    }
}
