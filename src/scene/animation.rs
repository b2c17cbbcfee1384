//! `[animation]` of a scene file: a frame count, channels linear from the first frame to the
//! last (`rotation = [0, 330]`) and keys (`[[animation.key]]` with a `frame` and any
//! channels), checked with the file's line numbers.

use serde::Deserialize;
use toml::Spanned;

use super::Ctx;
use crate::animation::{Animation, Channel, Track, MAX_FRAMES};
use crate::error::Result;

/// `[animation]` as written; [`AnimationSpec::animation`] builds the sequence.
#[derive(Clone, Debug, PartialEq)]
pub struct AnimationSpec {
    /// `frames`.
    pub frames: usize,
    /// Numbers linear from the first frame to the last: `(channel, from, to)`.
    pub linear: Vec<(Channel, f64, f64)>,
    /// Channels given by keys.
    pub keyed: Vec<Track>,
}

impl AnimationSpec {
    /// The sequence over `frames` frames (the file's, or `--frames`): the linear channels
    /// stretched over them, the keys as written (an error for a key past the last frame).
    pub fn animation(&self, frames: usize) -> Result<Animation> {
        let mut tracks: Vec<Track> = self
            .linear
            .iter()
            .map(|&(c, from, to)| Track::linear(c, frames, from, to))
            .collect();
        tracks.extend(self.keyed.iter().cloned());
        Animation::new(frames, tracks, "the scene's animation")
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawAnimation {
    frames: Option<Spanned<i64>>,
    rotation: Option<Spanned<[f64; 2]>>,
    orbit: Option<Spanned<[f64; 2]>>,
    fov: Option<Spanned<[f64; 2]>>,
    kd: Option<Spanned<[f64; 2]>>,
    eta: Option<Spanned<[f64; 2]>>,
    gamma_s: Option<Spanned<[f64; 2]>>,
    gamma_v: Option<Spanned<[f64; 2]>>,
    #[serde(default)]
    key: Vec<RawKey>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawKey {
    frame: Option<Spanned<i64>>,
    rotation: Option<Spanned<f64>>,
    orbit: Option<Spanned<f64>>,
    position: Option<Spanned<[f64; 3]>>,
    target: Option<Spanned<[f64; 3]>>,
    fov: Option<Spanned<f64>>,
    kd: Option<Spanned<f64>>,
    eta: Option<Spanned<f64>>,
    gamma_s: Option<Spanned<f64>>,
    gamma_v: Option<Spanned<f64>>,
}

impl RawKey {
    /// The channels this key sets, with their values and spans.
    fn values(&self) -> Vec<(Channel, [f64; 3], std::ops::Range<usize>)> {
        let number = |c: Channel, v: &Option<Spanned<f64>>| {
            v.as_ref().map(|v| (c, [*v.get_ref(), 0.0, 0.0], v.span()))
        };
        let point = |c: Channel, v: &Option<Spanned<[f64; 3]>>| {
            v.as_ref().map(|v| (c, *v.get_ref(), v.span()))
        };
        [
            number(Channel::Rotation, &self.rotation),
            number(Channel::Orbit, &self.orbit),
            point(Channel::Position, &self.position),
            point(Channel::Target, &self.target),
            number(Channel::Fov, &self.fov),
            number(Channel::Kd, &self.kd),
            number(Channel::Eta, &self.eta),
            number(Channel::GammaS, &self.gamma_s),
            number(Channel::GammaV, &self.gamma_v),
        ]
        .into_iter()
        .flatten()
        .collect()
    }
}

/// Checks `[animation]`; `start` is where the section begins (for errors without a key).
pub(super) fn build(
    ctx: &Ctx<'_>,
    raw: RawAnimation,
    start: std::ops::Range<usize>,
) -> Result<AnimationSpec> {
    let Some(frames) = &raw.frames else {
        return Err(ctx.err(start, "animation.frames", "the number of frames is needed"));
    };
    let n = *frames.get_ref();
    if !(1..=MAX_FRAMES as i64).contains(&n) {
        return Err(ctx.err(
            frames.span(),
            "animation.frames",
            format!("{n}: must lie in 1..={MAX_FRAMES}"),
        ));
    }
    let frames = n as usize;
    let mut linear = Vec::new();
    for (c, v) in [
        (Channel::Rotation, &raw.rotation),
        (Channel::Orbit, &raw.orbit),
        (Channel::Fov, &raw.fov),
        (Channel::Kd, &raw.kd),
        (Channel::Eta, &raw.eta),
        (Channel::GammaS, &raw.gamma_s),
        (Channel::GammaV, &raw.gamma_v),
    ] {
        if let Some(v) = v {
            let [from, to] = *v.get_ref();
            if !(from.is_finite() && to.is_finite()) {
                return Err(ctx.err(
                    v.span(),
                    &key_name(c),
                    format!("[{from}, {to}]: must be finite"),
                ));
            }
            linear.push((c, from, to));
        }
    }
    let mut keyed: Vec<Track> = Vec::new();
    for (i, k) in raw.key.iter().enumerate() {
        let key = format!("animation.key[{i}]");
        let values = k.values();
        let Some(frame) = &k.frame else {
            let span = values.first().map_or(start.clone(), |v| v.2.clone());
            return Err(ctx.err(span, &key, "needs the frame it sets"));
        };
        let f = *frame.get_ref();
        if !(0..frames as i64).contains(&f) {
            return Err(ctx.err(
                frame.span(),
                &format!("{key}.frame"),
                format!("{f}: the sequence has frames 0..={}", frames - 1),
            ));
        }
        if values.is_empty() {
            return Err(ctx.err(frame.span(), &key, "sets no channel"));
        }
        for (c, v, span) in values {
            let name = format!("{key}.{}", key_name(c).trim_start_matches("animation."));
            if !v.iter().all(|x| x.is_finite()) {
                return Err(ctx.err(span, &name, "must be finite"));
            }
            if linear.iter().any(|l| l.0 == c) {
                return Err(ctx.err(
                    span,
                    &name,
                    format!(
                        "{} is already linear in [animation]; give it one way",
                        c.name()
                    ),
                ));
            }
            let f = f as usize;
            match keyed.iter_mut().find(|t| t.channel == c) {
                Some(t) => {
                    if t.keys.iter().any(|(g, _)| *g == f) {
                        return Err(ctx.err(span, &name, format!("frame {f} is keyed twice")));
                    }
                    t.keys.push((f, v));
                    t.keys.sort_by_key(|(g, _)| *g);
                }
                None => keyed.push(Track {
                    channel: c,
                    keys: vec![(f, v)],
                }),
            }
        }
    }
    let spec = AnimationSpec {
        frames,
        linear,
        keyed,
    };
    // What remains (the values' own ranges) is checked with the scene's fabrics and camera.
    spec.animation(frames)
        .map_err(|e| ctx.err(start, "animation", e))?;
    Ok(spec)
}

/// The key of a channel in `[animation]`.
fn key_name(c: Channel) -> String {
    format!("animation.{}", c.name().replace('-', "_"))
}
