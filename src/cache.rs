//! On-disk cache of fitted lobes, keyed by the map's content and the fit settings, so a
//! static environment is fitted once (docs/method.md §5's fit is the slow, map-only part).
//!
//! The key is a 64-bit FNV-1a hash of the map's size and texels (after sanitising), the fit
//! settings, and [`CACHE_VERSION`]; the file is `<dir>/lobes-<key>.json` in the lobe JSON
//! format with the fit error beside the lobes. The directory is the caller's
//! ([`LobeSource::Cached`]); the library reads no environment variable and writes nowhere
//! else (the command line's default is `$SGCLOTH_CACHE_DIR`, else `$XDG_CACHE_HOME/sgcloth`,
//! else `~/.cache/sgcloth`). A missing, unreadable or corrupt entry is a miss, never an error.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::{FitConfig, LobeSource};
use crate::envmap::EnvMap;
use crate::sg::{validate_lobes, Lobe};

/// Bumped whenever the fit's algorithm or the meaning of its lobes changes, so older entries
/// stop matching (3: sources marked as spot lights).
pub const CACHE_VERSION: u64 = 3;

#[derive(Serialize, Deserialize)]
struct Entry {
    lobes: Vec<Lobe>,
    relative_error: f64,
}

/// 64-bit FNV-1a.
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

/// The cache key of fitting `env` with `config`.
pub fn key(env: &EnvMap, config: &FitConfig) -> u64 {
    let mut h = Fnv::new();
    h.bytes(&CACHE_VERSION.to_le_bytes());
    h.bytes(&env.width.to_le_bytes());
    h.bytes(&env.height.to_le_bytes());
    h.bytes(bytemuck::cast_slice(&env.texels));
    h.bytes(format!("{config:?}").as_bytes());
    h.0
}

fn entry_path(dir: &Path, key: u64) -> PathBuf {
    dir.join(format!("lobes-{key:016x}.json"))
}

/// What the cache did for a render's lobes ([`LobeSource::Cached`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CacheUse {
    /// Not used: the lobes are fitted without the cache, or given.
    Off,
    /// Found under `key`, with the fit's relative error.
    Hit {
        /// The entry's key.
        key: u64,
        /// The cached fit's relative error.
        relative_error: f64,
    },
    /// Not found: the fit is stored under `key` once it has run.
    Miss {
        /// The entry's key.
        key: u64,
    },
}

/// `source` with the cache applied: [`LobeSource::Cached`] becomes the cached lobes
/// ([`LobeSource::Given`]) on a hit and [`LobeSource::Fit`] on a miss; other sources are
/// returned as they are, with [`CacheUse::Off`].
pub fn resolve(env: &EnvMap, source: &LobeSource) -> (LobeSource, CacheUse) {
    let LobeSource::Cached { fit: config, dir } = source else {
        return (source.clone(), CacheUse::Off);
    };
    let key = key(env, config);
    match lookup(dir, env, config) {
        Some((lobes, relative_error)) => (
            LobeSource::Given(lobes),
            CacheUse::Hit {
                key,
                relative_error,
            },
        ),
        None => (LobeSource::Fit(*config), CacheUse::Miss { key }),
    }
}

/// The fit of `env` with `config` cached in `dir`, if any: lobes and relative error.
pub fn lookup(dir: &Path, env: &EnvMap, config: &FitConfig) -> Option<(Vec<Lobe>, f64)> {
    let path = entry_path(dir, key(env, config));
    let text = std::fs::read_to_string(&path).ok()?;
    let entry: Entry = serde_json::from_str(&text).ok()?;
    validate_lobes(&entry.lobes, &path).ok()?;
    // The fitted lobes, and with sources up to `max` more.
    let count = entry.lobes.len();
    let fits = count >= config.lobes && count <= config.lobe_capacity();
    (fits && entry.relative_error.is_finite()).then_some((entry.lobes, entry.relative_error))
}

/// Stores a fit in `dir`; failures (read-only disk) only cost a refit later.
pub fn store(dir: &Path, env: &EnvMap, config: &FitConfig, lobes: &[Lobe], relative_error: f64) {
    store_under(dir, key(env, config), lobes, relative_error);
}

/// Stores a fit in `dir` under `key` ([`key`]), unless it failed (a relative error that is
/// not finite, lobes out of their ranges); failures to write only cost a refit later.
pub fn store_under(dir: &Path, key: u64, lobes: &[Lobe], relative_error: f64) {
    // A failed fit (an error that is not finite, a lobe out of range) is never stored.
    if !relative_error.is_finite() || validate_lobes(lobes, Path::new("fit")).is_err() {
        return;
    }
    if std::fs::create_dir_all(dir).is_err() {
        return;
    }
    let entry = Entry {
        lobes: lobes.to_vec(),
        relative_error,
    };
    if let Ok(text) = serde_json::to_string(&entry) {
        let _ = crate::output::write_atomically(&entry_path(dir, key), text.as_bytes());
    }
}
