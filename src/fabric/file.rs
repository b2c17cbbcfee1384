//! Fabric files: TOML describing a [`Fabric`] (`assets/fabrics/README.md` documents the
//! keys), the built-in presets (the files of `assets/fabrics/`, compiled in), and the same
//! keys inline in a scene's `[[object]]`. Errors are [`Error::BadFileAt`]:
//! `file.toml:LINE: thread[1].kd: 1.5: k_d must lie in [0, 1]`.

use std::ops::Range;
use std::path::Path;

use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::Deserialize;
use toml::Spanned;

use super::{
    Fabric, FresnelMode, OffsetCurve, Thread, DEFAULT_TANGENT_SAMPLES, FRESNEL_NAMES, MAX_THREADS,
};
use crate::error::{Error, Result};
use crate::toml_source::Source;

/// The built-in presets, by name: the fabric files of `assets/fabrics/`.
const PRESETS: [(&str, &str); 8] = [
    (
        "linen-plain",
        include_str!("../../assets/fabrics/linen-plain.toml"),
    ),
    (
        "satin-charmeuse",
        include_str!("../../assets/fabrics/satin-charmeuse.toml"),
    ),
    (
        "sadeghi-linen-plain",
        include_str!("../../assets/fabrics/sadeghi-linen-plain.toml"),
    ),
    (
        "sadeghi-silk-crepe",
        include_str!("../../assets/fabrics/sadeghi-silk-crepe.toml"),
    ),
    (
        "sadeghi-satin-charmeuse",
        include_str!("../../assets/fabrics/sadeghi-satin-charmeuse.toml"),
    ),
    (
        "sadeghi-satin-back",
        include_str!("../../assets/fabrics/sadeghi-satin-back.toml"),
    ),
    (
        "sadeghi-silk-shot",
        include_str!("../../assets/fabrics/sadeghi-silk-shot.toml"),
    ),
    (
        "sadeghi-velvet",
        include_str!("../../assets/fabrics/sadeghi-velvet.toml"),
    ),
];

/// Names of the built-in presets, for help texts: the paper's two fabrics, then Sadeghi's six.
pub const PRESET_NAMES: [&str; PRESETS.len()] = {
    let mut names = [""; PRESETS.len()];
    let mut i = 0;
    while i < PRESETS.len() {
        names[i] = PRESETS[i].0;
        i += 1;
    }
    names
};

/// A built-in preset by name; the error names the value and the known names.
pub fn preset(name: &str) -> Result<Fabric> {
    let (_, text) = PRESETS.iter().find(|(n, _)| *n == name).ok_or_else(|| {
        Error::param(
            "fabric",
            name,
            format!("unknown preset; known: {}", PRESET_NAMES.join(", ")),
        )
    })?;
    parse(
        text,
        &Path::new("assets/fabrics").join(format!("{name}.toml")),
    )
}

/// Reads and parses a fabric file.
pub fn load(path: &Path) -> Result<Fabric> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse(&text, path)
}

/// Parses a fabric file's text; `path` names the file in messages and is the base of a
/// relative `preset` path.
pub fn parse(text: &str, path: &Path) -> Result<Fabric> {
    let src = Source { text, path };
    let raw: RawFabric = toml::from_str(text).map_err(|e| src.toml_error(&e))?;
    build(&src, "", raw, 0..0)
}

/// A preset name, or a fabric file's path when it ends in `.toml` (relative paths against
/// `src`'s file).
fn named(src: &Source, key: &str, name: &Spanned<String>) -> Result<Fabric> {
    let n = name.get_ref();
    if n.ends_with(".toml") {
        return load(&src.resolve(n));
    }
    preset(n).map_err(|_| {
        src.err(
            name.span(),
            key,
            format!(
                "unknown preset \"{n}\"; known: {} (or a fabric file's path, ending in .toml)",
                PRESET_NAMES.join(", ")
            ),
        )
    })
}

/// A scene's `fabric = ...` value: a preset name or file path, or a table of fabric keys.
pub(crate) enum FabricValue {
    /// `fabric = "NAME"` or `fabric = "PATH.toml"`.
    Name(String),
    /// `fabric = { ... }` or `[object.fabric]`.
    Table(Box<RawFabric>),
}

impl<'de> Deserialize<'de> for FabricValue {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = FabricValue;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a preset name, a fabric file's path or a table of fabric keys")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> std::result::Result<FabricValue, E> {
                Ok(FabricValue::Name(v.to_string()))
            }
            fn visit_map<A: MapAccess<'de>>(
                self,
                map: A,
            ) -> std::result::Result<FabricValue, A::Error> {
                RawFabric::deserialize(de::value::MapAccessDeserializer::new(map))
                    .map(|f| FabricValue::Table(Box::new(f)))
            }
        }
        d.deserialize_any(V)
    }
}

/// The fabric of a scene's `fabric` value at `key` (`object[0].fabric`).
pub(crate) fn from_value(src: &Source, key: &str, value: Spanned<FabricValue>) -> Result<Fabric> {
    let span = value.span();
    match value.into_inner() {
        FabricValue::Name(name) => named(src, key, &Spanned::new(span, name)),
        FabricValue::Table(raw) => build(src, key, *raw, span),
    }
}

/// A fabric table as written.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFabric {
    preset: Option<Spanned<String>>,
    eta: Option<Spanned<f64>>,
    fresnel: Option<Spanned<String>>,
    masking: Option<Spanned<bool>>,
    reweighting: Option<Spanned<bool>>,
    tangent_samples: Option<Spanned<i64>>,
    thread: Option<Vec<Spanned<RawThread>>>,
    // A single thread's keys, written at the top level.
    albedo: Option<Spanned<[f64; 3]>>,
    albedo_scale: Option<Spanned<f64>>,
    kd: Option<Spanned<f64>>,
    gamma_s: Option<Spanned<f64>>,
    gamma_v: Option<Spanned<f64>>,
    coverage: Option<Spanned<f64>>,
    offsets: Option<Spanned<Vec<f64>>>,
    lengths: Option<Spanned<Vec<f64>>>,
}

/// A `[[thread]]` table as written.
#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawThread {
    albedo: Option<Spanned<[f64; 3]>>,
    albedo_scale: Option<Spanned<f64>>,
    kd: Option<Spanned<f64>>,
    gamma_s: Option<Spanned<f64>>,
    gamma_v: Option<Spanned<f64>>,
    coverage: Option<Spanned<f64>>,
    offsets: Option<Spanned<Vec<f64>>>,
    lengths: Option<Spanned<Vec<f64>>>,
}

impl RawFabric {
    /// The thread keys written at the top level, taken out.
    fn take_top_thread(&mut self) -> Option<RawThread> {
        let t = RawThread {
            albedo: self.albedo.take(),
            albedo_scale: self.albedo_scale.take(),
            kd: self.kd.take(),
            gamma_s: self.gamma_s.take(),
            gamma_v: self.gamma_v.take(),
            coverage: self.coverage.take(),
            offsets: self.offsets.take(),
            lengths: self.lengths.take(),
        };
        t.first_span().is_some().then_some(t)
    }
}

impl RawThread {
    /// The span of the first key given, if any.
    fn first_span(&self) -> Option<Range<usize>> {
        [
            self.albedo.as_ref().map(Spanned::span),
            self.albedo_scale.as_ref().map(Spanned::span),
            self.kd.as_ref().map(Spanned::span),
            self.gamma_s.as_ref().map(Spanned::span),
            self.gamma_v.as_ref().map(Spanned::span),
            self.coverage.as_ref().map(Spanned::span),
            self.offsets.as_ref().map(Spanned::span),
            self.lengths.as_ref().map(Spanned::span),
        ]
        .into_iter()
        .flatten()
        .min_by_key(|s| s.start)
    }
}

/// `key.name`, or `name` at the top level of a file.
fn join(key: &str, name: &str) -> String {
    if key.is_empty() {
        name.to_string()
    } else {
        format!("{key}.{name}")
    }
}

fn build(src: &Source, key: &str, mut raw: RawFabric, span: Range<usize>) -> Result<Fabric> {
    let base = match &raw.preset {
        Some(p) => Some(named(src, &join(key, "preset"), p)?),
        None => None,
    };
    let eta = match (&raw.eta, &base) {
        (Some(e), _) => {
            let v = *e.get_ref();
            super::validate_eta(v).map_err(|e| {
                src.range_err(
                    span_of(&raw.eta, &span),
                    &join(key, "eta"),
                    &v.to_string(),
                    e,
                )
            })?;
            v
        }
        (None, Some(b)) => b.eta,
        (None, None) => {
            return Err(src.err(
                span,
                &join(key, "eta"),
                "missing eta (give every parameter, or a preset to start from)",
            ))
        }
    };
    let fresnel = match &raw.fresnel {
        Some(f) => FresnelMode::parse(f.get_ref()).map_err(|_| {
            src.err(
                f.span(),
                &join(key, "fresnel"),
                format!(
                    "unknown Fresnel mode \"{}\"; known: {}",
                    f.get_ref(),
                    FRESNEL_NAMES.join(", ")
                ),
            )
        })?,
        None => base.as_ref().map_or(FresnelMode::Schlick, |b| b.fresnel),
    };
    let flag =
        |v: &Option<Spanned<bool>>, from_base: bool| v.as_ref().map_or(from_base, |v| *v.get_ref());
    let masking = flag(&raw.masking, base.as_ref().is_some_and(|b| b.masking));
    let reweighting = flag(
        &raw.reweighting,
        base.as_ref().is_some_and(|b| b.reweighting),
    );
    let tangent_samples = match &raw.tangent_samples {
        Some(n) => {
            let v = *n.get_ref();
            let samples = u32::try_from(v).unwrap_or(0);
            if !(1..=super::MAX_TANGENT_SAMPLES).contains(&samples) {
                return Err(src.err(
                    n.span(),
                    &join(key, "tangent_samples"),
                    format!("{v}: must lie in 1..={}", super::MAX_TANGENT_SAMPLES),
                ));
            }
            samples
        }
        None => base
            .as_ref()
            .map_or(DEFAULT_TANGENT_SAMPLES, |b| b.tangent_samples),
    };
    let base_threads = base.map(|b| b.threads).unwrap_or_default();

    let top = raw.take_top_thread();
    let threads = match (raw.thread.take(), top) {
        (Some(_), Some(t)) => {
            return Err(src.err(
                t.first_span().unwrap_or(span),
                key,
                "thread keys at the top level and [[thread]] tables: give one or the other",
            ))
        }
        (Some(list), None) => {
            if list.is_empty() || list.len() > MAX_THREADS {
                return Err(src.err(
                    span,
                    &join(key, "thread"),
                    format!("{} threads: a fabric has 1..={MAX_THREADS}", list.len()),
                ));
            }
            let count = list.len();
            list.into_iter()
                .enumerate()
                .map(|(k, t)| {
                    let s = t.span();
                    thread(
                        src,
                        &join(key, &format!("thread[{k}]")),
                        t.into_inner(),
                        base_threads.get(k),
                        count,
                        s,
                    )
                })
                .collect::<Result<Vec<_>>>()?
        }
        (None, Some(t)) => match base_threads.as_slice() {
            [] => vec![thread(src, key, t, None, 1, span.clone())?],
            [b] => vec![thread(src, key, t, Some(b), 1, span.clone())?],
            more => {
                return Err(src.err(
                    t.first_span().unwrap_or(span),
                    key,
                    format!(
                        "the preset has {} threads: set thread keys in [[thread]] tables",
                        more.len()
                    ),
                ))
            }
        },
        (None, None) if base_threads.is_empty() => {
            return Err(src.err(
                span,
                key,
                "missing albedo, kd, gamma_s, gamma_v (a thread's keys, or [[thread]] tables; \
                 or a preset to start from)",
            ))
        }
        (None, None) => base_threads,
    };
    let total: f64 = threads.iter().map(|t| t.coverage).sum();
    let fabric = Fabric {
        eta,
        fresnel,
        threads,
        masking,
        reweighting,
        tangent_samples,
    };
    fabric.validate().map_err(|e| {
        src.err(
            span.clone(),
            &join(key, "thread"),
            match e {
                Error::BadParameter { name, .. } if name == "coverage" => {
                    format!("coverages sum to {total}: they must sum to at most 1")
                }
                other => other.to_string(),
            },
        )
    })?;
    Ok(fabric)
}

fn span_of<T>(v: &Option<Spanned<T>>, fallback: &Range<usize>) -> Range<usize> {
    v.as_ref().map_or(fallback.clone(), Spanned::span)
}

/// One thread at `key` (`thread[1]`, or the fabric's key for top-level thread keys), from
/// `base` (the preset's thread in the same place) and the keys given; `count` threads in all.
fn thread(
    src: &Source,
    key: &str,
    raw: RawThread,
    base: Option<&Thread>,
    count: usize,
    span: Range<usize>,
) -> Result<Thread> {
    if base.is_none() {
        let missing: Vec<&str> = [
            ("albedo", raw.albedo.is_none()),
            ("kd", raw.kd.is_none()),
            ("gamma_s", raw.gamma_s.is_none()),
            ("gamma_v", raw.gamma_v.is_none()),
            ("coverage", raw.coverage.is_none() && count > 1),
        ]
        .into_iter()
        .filter_map(|(n, m)| m.then_some(n))
        .collect();
        if !missing.is_empty() {
            return Err(src.err(
                span,
                key,
                format!(
                    "missing {} (give every parameter, or a preset to start from)",
                    missing.join(", ")
                ),
            ));
        }
    }
    let mut t = base.cloned().unwrap_or(Thread {
        albedo: [0.0; 3],
        kd: 0.0,
        gamma_s: 1.0,
        gamma_v: 1.0,
        coverage: 1.0,
        curve: OffsetCurve::straight(),
    });
    match (&raw.albedo, &raw.albedo_scale) {
        (Some(a), scale) => {
            let k = match scale {
                Some(s) => {
                    let v = *s.get_ref();
                    if !(v.is_finite() && v >= 0.0) {
                        return Err(src.err(
                            s.span(),
                            &join(key, "albedo_scale"),
                            format!("{v}: must be finite and >= 0"),
                        ));
                    }
                    v
                }
                None => 1.0,
            };
            t.albedo = a.get_ref().map(|c| c * k);
        }
        (None, Some(s)) => {
            return Err(src.err(
                s.span(),
                &join(key, "albedo_scale"),
                "albedo_scale scales the albedo given beside it: give albedo too",
            ))
        }
        (None, None) => {}
    }
    if let Some(v) = &raw.kd {
        t.kd = *v.get_ref();
    }
    if let Some(v) = &raw.gamma_s {
        t.gamma_s = v.get_ref().to_radians();
    }
    if let Some(v) = &raw.gamma_v {
        t.gamma_v = v.get_ref().to_radians();
    }
    if let Some(v) = &raw.coverage {
        t.coverage = *v.get_ref();
    }
    if raw.offsets.is_some() || raw.lengths.is_some() {
        let offsets: Vec<f64> = match &raw.offsets {
            Some(o) => o.get_ref().clone(),
            None => t.curve.offsets().iter().map(|a| a.to_degrees()).collect(),
        };
        let lengths: Vec<f64> = match &raw.lengths {
            Some(l) => l.get_ref().clone(),
            // New offsets without lengths: equal segments.
            None if raw.offsets.is_some() => vec![1.0; offsets.len().saturating_sub(1)],
            None => t.curve.lengths().to_vec(),
        };
        t.curve = OffsetCurve::from_degrees(&offsets, &lengths)
            .map_err(|e| located(src, key, &raw, &span, e))?;
    }
    t.validate()
        .map_err(|e| located(src, key, &raw, &span, e))?;
    Ok(t)
}

/// A thread parameter's range error at the key and line of the value that caused it.
fn located(src: &Source, key: &str, raw: &RawThread, span: &Range<usize>, e: Error) -> Error {
    let Error::BadParameter {
        name,
        value,
        message,
    } = &e
    else {
        return src.err(span.clone(), key, e);
    };
    let (sub, s) = match name.as_str() {
        "kd" => ("kd".to_string(), span_of(&raw.kd, span)),
        "gamma-s" => ("gamma_s".into(), span_of(&raw.gamma_s, span)),
        "gamma-v" => ("gamma_v".into(), span_of(&raw.gamma_v, span)),
        "coverage" => ("coverage".into(), span_of(&raw.coverage, span)),
        "offsets" => ("offsets".into(), span_of(&raw.offsets, span)),
        "lengths" => ("lengths".into(), span_of(&raw.lengths, span)),
        channel => {
            let c = ["albedo.R", "albedo.G", "albedo.B"]
                .iter()
                .position(|n| *n == channel)
                .unwrap_or(0);
            (format!("albedo[{c}]"), span_of(&raw.albedo, span))
        }
    };
    src.err(s, &join(key, &sub), format!("{value}: {message}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fabric::Scattering;

    fn fails(text: &str, line: usize, key: &str) -> String {
        let e = parse(text, Path::new("my.toml")).unwrap_err();
        let s = e.to_string();
        let want = if key.is_empty() {
            format!("my.toml:{line}: ")
        } else {
            format!("my.toml:{line}: {key}: ")
        };
        assert!(s.starts_with(&want), "{s:?} should start with {want:?}");
        s
    }

    #[test]
    fn presets_parse_and_validate() {
        for name in PRESET_NAMES {
            let f = preset(name).unwrap_or_else(|e| panic!("{name}: {e}"));
            f.validate().unwrap();
            let sadeghi = name.starts_with("sadeghi-");
            assert_eq!(f.threads.len(), if sadeghi { 2 } else { 1 }, "{name}");
            assert_eq!(f.as_single().is_none(), sadeghi, "{name}");
        }
        // The paper's presets are exactly the scattering functions the passes render.
        assert_eq!(
            preset("linen-plain").unwrap().as_single(),
            Some(Scattering::linen_plain())
        );
        assert_eq!(
            preset("satin-charmeuse").unwrap().as_single(),
            Some(Scattering::satin_charmeuse())
        );
        assert!(preset("silk")
            .unwrap_err()
            .to_string()
            .contains("sadeghi-velvet"));
    }

    #[test]
    fn sadeghi_table_values() {
        let f = preset("sadeghi-satin-charmeuse").unwrap();
        assert_eq!(f.eta, 1.539);
        assert_eq!(f.fresnel, FresnelMode::Exact);
        assert!(f.masking && f.reweighting);
        let [warp, weft] = f.threads.as_slice() else {
            panic!("two threads");
        };
        assert!((warp.albedo[1] - 0.37 * 0.035).abs() < 1e-15);
        assert_eq!((warp.coverage, weft.coverage), (0.9, 0.1));
        assert_eq!(warp.curve.offsets().len(), 8);
        assert_eq!(f.tangent_offsets(0).len(), DEFAULT_TANGENT_SAMPLES as usize);
        assert_eq!(f.tangent_offsets(1), vec![0.0]);
        let velvet = preset("sadeghi-velvet").unwrap();
        assert_eq!(velvet.threads[1].curve.lengths(), &[0.5, 0.0, 0.5]);
        assert!((velvet.threads[0].curve.offsets()[0] + std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    }

    #[test]
    fn overrides_start_from_a_preset() {
        let f = parse(
            "preset = \"linen-plain\"\nkd = 0.5\nfresnel = \"exact\"\n",
            Path::new("f.toml"),
        )
        .unwrap();
        assert_eq!(f.threads[0].kd, 0.5);
        assert_eq!(f.fresnel, FresnelMode::Exact);
        let f = parse(
            "preset = \"sadeghi-silk-shot\"\ntangent_samples = 8\n[[thread]]\n[[thread]]\nkd = 0.4\n",
            Path::new("f.toml"),
        )
        .unwrap();
        assert_eq!(f.tangent_samples, 8);
        assert_eq!(
            f.threads[0],
            preset("sadeghi-silk-shot").unwrap().threads[0]
        );
        assert_eq!(f.threads[1].kd, 0.4);
        // One thread of a two-thread preset: the weft goes.
        let f = parse(
            "preset = \"sadeghi-velvet\"\n[[thread]]\ncoverage = 1\n",
            Path::new("f.toml"),
        )
        .unwrap();
        assert_eq!(f.threads.len(), 1);
    }

    #[test]
    fn errors_name_file_line_and_key() {
        let two = "eta = 1.5\n[[thread]]\nalbedo = [0.5, 0.5, 0.5]\nkd = 0.2\ngamma_s = 5\ngamma_v = 10\ncoverage = 0.5\n[[thread]]\nalbedo = [0.5, 0.5, 0.5]\nkd = 1.5\ngamma_s = 5\ngamma_v = 10\ncoverage = 0.5\n";
        let e = fails(two, 10, "thread[1].kd");
        assert!(e.contains("1.5") && e.contains("[0, 1]"), "{e}");
        let ok = two.replace("kd = 1.5", "kd = 0.5");
        parse(&ok, Path::new("my.toml")).unwrap();
        // (replaced, by, line, key, a value the message names)
        #[rustfmt::skip]
        let edits: &[(&str, &str, usize, &str, &str)] = &[
            ("coverage = 0.5\n[[", "coverage = 0.9\n[[", 1, "thread", "sum to 1.4"),
            ("coverage = 0.5\n[[", "[[", 2, "thread[0]", ""),
            ("kd = 0.5", "kd = 0.5\noffsets = [0, 95]\nlengths = [1]", 11, "thread[1].offsets", "95"),
            ("kd = 0.5", "kd = 0.5\noffsets = [0, 5]\nlengths = [1, 2]", 11, "thread[1].offsets", ""),
            ("kd = 0.5", "kd = 0.5\noffsets = [0, 5]\nlengths = [0]", 12, "thread[1].lengths", ""),
            ("albedo = [0.5, 0.5, 0.5]\nkd = 0.5", "albedo = [0.5, 2, 0.5]\nkd = 0.5", 9, "thread[1].albedo[1]", "2"),
            ("kd = 0.5", "kd = 0.5\nalbedo_scale = -1", 11, "thread[1].albedo_scale", ""),
            // Both threads' gamma_s: the first is reported.
            ("gamma_s = 5", "gamma_s = 0", 5, "thread[0].gamma_s", ""),
            ("eta = 1.5", "eta = 1", 1, "eta", ""),
            ("eta = 1.5", "eta = 1.5\nfresnel = \"fast\"", 2, "fresnel", ""),
            ("eta = 1.5", "eta = 1.5\ntangent_samples = 0", 2, "tangent_samples", ""),
            ("eta = 1.5", "eta = 1.5\nspeed = 3", 2, "speed", ""),
            ("eta = 1.5", "eta = 1.5\npreset = \"silk\"", 2, "preset", ""),
        ];
        for &(from, to, line, key, names) in edits {
            let e = fails(&ok.replace(from, to), line, key);
            assert!(e.contains(names), "{e}");
        }
        fails(&ok.replace("eta = 1.5\n", ""), 1, "eta");
        fails(&format!("{ok}[[thread]]\nkd = 0.1\n"), 1, "thread");
        assert!(fails("eta = 1.5\n", 1, "").contains("albedo"));
        let e = fails("preset = \"sadeghi-velvet\"\nkd = 0.1\n", 2, "");
        assert!(e.contains("[[thread]]"), "{e}");
        fails("eta = 1.5\nkd = \"x\"\n", 2, "kd");
    }
}
