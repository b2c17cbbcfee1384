//! TOML files with located messages: `file.toml:LINE: key: message` for the scene and
//! fabric parsers ([`crate::scene`], [`crate::fabric::file`]), keys as dotted paths read from
//! the document's spans ([`keys`]).

use std::ops::Range;
use std::path::{Path, PathBuf};

use crate::error::Error;

pub(crate) mod keys;
use keys::{key_at, line_of};

/// A TOML text and the file it came from, for messages that name the file, line and key.
pub(crate) struct Source<'a> {
    /// The text.
    pub text: &'a str,
    /// The file: named in messages, the base of relative paths.
    pub path: &'a Path,
}

impl Source<'_> {
    /// `path:LINE: key: message`, the line of byte `span.start`.
    pub(crate) fn err(
        &self,
        span: Range<usize>,
        key: &str,
        message: impl std::fmt::Display,
    ) -> Error {
        Error::file_at(
            self.path,
            line_of(self.text, span.start),
            key,
            message.to_string(),
        )
    }

    /// A value the configuration type's `validate` refused, as `shown: what is wrong` (the
    /// value as written, and the parameter's name where the message needs it), at `key`.
    pub(crate) fn range_err(&self, span: Range<usize>, key: &str, shown: &str, e: Error) -> Error {
        let message = match &e {
            Error::BadParameter { message, .. } if shown.is_empty() => message.clone(),
            // A key of several values: which one is out of range.
            Error::BadParameter { name, message, .. } if shown.starts_with('[') => {
                format!("{shown}: {name} {message}")
            }
            Error::BadParameter { message, .. } => format!("{shown}: {message}"),
            other => other.to_string(),
        };
        self.err(span, key, message)
    }

    /// The one of `all` whose `name` is `value`'s string, or an error at `key` naming the
    /// unknown value (`unknown WHAT "value"; known: ...`) and the known names.
    pub(crate) fn named<T: Copy>(
        &self,
        value: &toml::Spanned<String>,
        key: &str,
        what: &str,
        all: &[T],
        name: fn(T) -> &'static str,
    ) -> Result<T, Error> {
        let given = value.get_ref();
        all.iter()
            .copied()
            .find(|&v| name(v) == given)
            .ok_or_else(|| {
                let known: Vec<&str> = all.iter().map(|&v| name(v)).collect();
                self.err(
                    value.span(),
                    key,
                    format!("unknown {what} \"{given}\"; known: {}", known.join(", ")),
                )
            })
    }

    pub(crate) fn toml_error(&self, e: &toml::de::Error) -> Error {
        let message = e.message().trim();
        match e.span() {
            Some(span) => {
                // The tokens the parser expected, back-quoted in its message.
                let expected: Vec<&str> = message.split('`').skip(1).step_by(2).collect();
                let key = key_at(self.text, span.start, &expected);
                if key.is_empty() {
                    // Before any key: the text is not TOML at all, or starts badly.
                    return self.err(span, "", format!("not a valid TOML file: {message}"));
                }
                self.err(span, &key, message)
            }
            None => Error::file_at(self.path, 1, "", message),
        }
    }

    pub(crate) fn resolve(&self, p: &str) -> PathBuf {
        let p = Path::new(p);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.path.parent().unwrap_or(Path::new("")).join(p)
        }
    }
}
