//! Animations: what a sequence of frames changes — the environment's rotation, the camera
//! (an orbit about its target, its position, target and field of view) and the fabric
//! parameters — as keys per channel, linear between keys and held before the first key and
//! after the last. A frame's state depends on its index alone, so any range of a sequence
//! renders exactly as in the whole sequence.

use glam::Vec3;

use crate::config::Camera;
use crate::error::{Error, Result};
use crate::fabric::Fabric;

/// Most frames of one sequence.
pub const MAX_FRAMES: usize = 100_000;

/// What a track animates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    /// The environment's rotation about +Y, degrees, added to the scene's
    /// ([`crate::scene::EnvironmentSpec::rotation_deg`]'s convention).
    Rotation,
    /// The camera's orbit about its target around +Y, degrees ([`Camera::orbited`]).
    Orbit,
    /// The camera's position (before the orbit).
    Position,
    /// The camera's target.
    Target,
    /// The camera's vertical field of view, degrees.
    Fov,
    /// Every thread's isotropic fraction `k_d`.
    Kd,
    /// The fabric's refractive index.
    Eta,
    /// Every thread's surface width, degrees.
    GammaS,
    /// Every thread's volume width, degrees.
    GammaV,
}

impl Channel {
    /// Every channel, in the order of [`Channel::name`]'s list.
    pub const ALL: [Channel; 9] = [
        Channel::Rotation,
        Channel::Orbit,
        Channel::Position,
        Channel::Target,
        Channel::Fov,
        Channel::Kd,
        Channel::Eta,
        Channel::GammaS,
        Channel::GammaV,
    ];

    /// The name in `--animate` and in scene files (`gamma_s` is also taken for `gamma-s`).
    pub fn name(self) -> &'static str {
        match self {
            Channel::Rotation => "rotation",
            Channel::Orbit => "orbit",
            Channel::Position => "position",
            Channel::Target => "target",
            Channel::Fov => "fov",
            Channel::Kd => "kd",
            Channel::Eta => "eta",
            Channel::GammaS => "gamma-s",
            Channel::GammaV => "gamma-v",
        }
    }

    /// The channel named `name`.
    pub fn parse(name: &str) -> Option<Channel> {
        let name = name.replace('_', "-");
        Channel::ALL.into_iter().find(|c| c.name() == name)
    }

    /// Whether its values are points (position, target) rather than numbers.
    pub fn is_point(self) -> bool {
        matches!(self, Channel::Position | Channel::Target)
    }

    /// Whether it moves the camera.
    pub fn moves_camera(self) -> bool {
        matches!(
            self,
            Channel::Orbit | Channel::Position | Channel::Target | Channel::Fov
        )
    }

    /// Whether it changes the fabrics.
    pub fn changes_fabric(self) -> bool {
        matches!(
            self,
            Channel::Kd | Channel::Eta | Channel::GammaS | Channel::GammaV
        )
    }
}

/// One channel's keys: `(frame, value)` in increasing frame order (a number in `value[0]`).
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// What it animates.
    pub channel: Channel,
    /// The keys, at least one, frames strictly increasing.
    pub keys: Vec<(usize, [f64; 3])>,
}

impl Track {
    /// A number from `from` at the first frame to `to` at the last of `frames` (`from`
    /// alone for one frame).
    pub fn linear(channel: Channel, frames: usize, from: f64, to: f64) -> Track {
        let mut keys = vec![(0, [from, 0.0, 0.0])];
        if frames > 1 {
            keys.push((frames - 1, [to, 0.0, 0.0]));
        }
        Track { channel, keys }
    }

    /// The value at frame `k`: linear between the keys around it, the nearest key's outside.
    pub fn at(&self, k: usize) -> [f64; 3] {
        let keys = &self.keys;
        let Some(next) = keys.iter().position(|(f, _)| *f >= k) else {
            return keys.last().map_or([0.0; 3], |(_, v)| *v);
        };
        let (f1, v1) = keys[next];
        if f1 == k || next == 0 {
            return v1;
        }
        let (f0, v0) = keys[next - 1];
        let t = (k - f0) as f64 / (f1 - f0) as f64;
        std::array::from_fn(|i| v0[i] + t * (v1[i] - v0[i]))
    }

    fn number_at(&self, k: usize) -> f64 {
        self.at(k)[0]
    }
}

/// What a sequence of frames animates.
#[derive(Clone, Debug, PartialEq)]
pub struct Animation {
    /// Frames in the sequence (1..=[`MAX_FRAMES`]).
    pub frames: usize,
    /// At most one track per channel.
    pub tracks: Vec<Track>,
}

impl Animation {
    /// `frames` frames with `tracks`, checked: the frame count, one track per channel, keys
    /// within the frames in increasing order, finite values (`what` names the source in
    /// errors: `--animate`, a scene file's `animation`).
    pub fn new(frames: usize, tracks: Vec<Track>, what: &str) -> Result<Animation> {
        if !(1..=MAX_FRAMES).contains(&frames) {
            return Err(Error::param(
                &format!("{what} frames"),
                frames,
                format!("must lie in 1..={MAX_FRAMES}"),
            ));
        }
        for (i, t) in tracks.iter().enumerate() {
            let name = t.channel.name();
            if tracks[..i].iter().any(|u| u.channel == t.channel) {
                return Err(Error::param(
                    what,
                    name,
                    "animated twice: give each channel once",
                ));
            }
            if t.keys.is_empty() {
                return Err(Error::param(what, name, "needs at least one key"));
            }
            for (j, (f, v)) in t.keys.iter().enumerate() {
                if j > 0 && *f <= t.keys[j - 1].0 {
                    return Err(Error::param(
                        &format!("{what} {name}"),
                        format!("key at frame {f}"),
                        "keys must be in increasing frame order, one per frame",
                    ));
                }
                if *f >= frames {
                    return Err(Error::param(
                        &format!("{what} {name}"),
                        format!("key at frame {f}"),
                        format!("the sequence has frames 0..={}", frames - 1),
                    ));
                }
                if !v.iter().all(|x| x.is_finite()) {
                    return Err(Error::param(
                        &format!("{what} {name}"),
                        format!("{v:?} at frame {f}"),
                        "must be finite",
                    ));
                }
            }
        }
        Ok(Animation { frames, tracks })
    }

    /// One frame, nothing animated.
    pub fn still() -> Animation {
        Animation {
            frames: 1,
            tracks: Vec::new(),
        }
    }

    /// The track of `channel`, if animated.
    pub fn track(&self, channel: Channel) -> Option<&Track> {
        self.tracks.iter().find(|t| t.channel == channel)
    }

    /// Whether the environment turns.
    pub fn turns_environment(&self) -> bool {
        self.track(Channel::Rotation).is_some()
    }

    /// Whether the camera moves.
    pub fn moves_camera(&self) -> bool {
        self.tracks.iter().any(|t| t.channel.moves_camera())
    }

    /// The environment's rotation at frame `k`, degrees (0 when it does not turn).
    pub fn rotation_at(&self, k: usize) -> f64 {
        self.track(Channel::Rotation)
            .map_or(0.0, |t| t.number_at(k))
    }

    /// The camera at frame `k`: `base` with the keyed position, target and field of view,
    /// then orbited about its target.
    pub fn camera_at(&self, base: &Camera, k: usize) -> Camera {
        let point = |c: Channel, v: Vec3| {
            self.track(c).map_or(v, |t| {
                let [x, y, z] = t.at(k);
                Vec3::new(x as f32, y as f32, z as f32)
            })
        };
        let camera = Camera {
            eye: point(Channel::Position, base.eye),
            target: point(Channel::Target, base.target),
            fov_y_deg: self
                .track(Channel::Fov)
                .map_or(base.fov_y_deg, |t| t.number_at(k) as f32),
        };
        match self.track(Channel::Orbit) {
            Some(t) => camera.orbited(t.number_at(k)),
            None => camera,
        }
    }

    /// `base` at frame `k`: `k_d` and the widths set on every thread, `eta` on the fabric.
    pub fn fabric_at(&self, base: &Fabric, k: usize) -> Fabric {
        let mut f = base.clone();
        for t in self.tracks.iter().filter(|t| t.channel.changes_fabric()) {
            let v = t.number_at(k);
            if t.channel == Channel::Eta {
                f.eta = v;
            }
            for thread in &mut f.threads {
                match t.channel {
                    Channel::Kd => thread.kd = v,
                    Channel::GammaS => thread.gamma_s = v.to_radians(),
                    Channel::GammaV => thread.gamma_v = v.to_radians(),
                    _ => {}
                }
            }
        }
        f
    }

    /// Checks every frame's fabrics (each of `bases`) and, when the camera moves, every
    /// frame's camera from `base_camera` (`None`: no object has a camera, so none may
    /// move); the error names the frame.
    pub fn check(&self, bases: &[Fabric], base_camera: Option<&Camera>) -> Result<()> {
        let frame_err = |k: usize, e: Error| Error::usage(format!("animation, frame {k}: {e}"));
        if self.tracks.iter().any(|t| t.channel.changes_fabric()) {
            // Linear between valid keys stays valid (every bound is convex): the keys and
            // the ends suffice.
            let mut frames: Vec<usize> = vec![0, self.frames - 1];
            for t in &self.tracks {
                frames.extend(t.keys.iter().map(|(f, _)| *f).filter(|f| *f < self.frames));
            }
            for k in frames {
                for base in bases {
                    self.fabric_at(base, k)
                        .validate()
                        .map_err(|e| frame_err(k, e))?;
                }
            }
        }
        if self.moves_camera() {
            let Some(base) = base_camera else {
                return Err(Error::param(
                    "animation",
                    "camera",
                    "no object is seen by a camera (a G-buffer given as texels): nothing \
                     to move",
                ));
            };
            for k in 0..self.frames {
                self.camera_at(base, k)
                    .validate()
                    .map_err(|e| frame_err(k, e))?;
            }
        }
        Ok(())
    }
}

/// Parses one `--animate CHANNEL:FROM:TO` over `frames` frames (numbers only: position and
/// target are keyed in scene files).
pub fn parse_linear(arg: &str, frames: usize) -> Result<Track> {
    let numbers: Vec<&str> = Channel::ALL
        .iter()
        .filter(|c| !c.is_point())
        .map(|c| c.name())
        .collect();
    let bad = || {
        Error::usage(format!(
            "invalid --animate {arg:?}: expected PARAM:FROM:TO with PARAM one of {} (angles \
             and widths in degrees; position and target are keyed in a scene file's \
             [animation])",
            numbers.join(", ")
        ))
    };
    let parts: Vec<&str> = arg.split(':').collect();
    let [name, from, to] = parts.as_slice() else {
        return Err(bad());
    };
    let channel = Channel::parse(name)
        .filter(|c| !c.is_point())
        .ok_or_else(bad)?;
    let from: f64 = from.trim().parse().map_err(|_| bad())?;
    let to: f64 = to.trim().parse().map_err(|_| bad())?;
    Ok(Track::linear(channel, frames, from, to))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fabric::Scattering;

    #[test]
    fn tracks_interpolate_between_keys_and_hold_outside() {
        let t = Track {
            channel: Channel::Fov,
            keys: vec![(2, [10.0, 0.0, 0.0]), (6, [30.0, 0.0, 0.0])],
        };
        let at: Vec<f64> = (0..9).map(|k| t.at(k)[0]).collect();
        assert_eq!(at, [10.0, 10.0, 10.0, 15.0, 20.0, 25.0, 30.0, 30.0, 30.0]);
        let l = Track::linear(Channel::Rotation, 12, 0.0, 330.0);
        assert_eq!(l.at(0)[0], 0.0);
        assert_eq!(l.at(11)[0], 330.0);
        assert!((l.at(4)[0] - 120.0).abs() < 1e-12);
    }

    #[test]
    fn bad_tracks_are_refused_by_name() {
        let key = |f: usize, v: f64| (f, [v, 0.0, 0.0]);
        let track = |keys| Track {
            channel: Channel::Orbit,
            keys,
        };
        let cases = [
            (vec![track(vec![key(3, 1.0), key(3, 2.0)])], "increasing"),
            (vec![track(vec![key(12, 1.0)])], "frames 0..=11"),
            (vec![track(vec![key(0, f64::NAN)])], "finite"),
            (
                vec![track(vec![]), track(vec![key(0, 1.0)])],
                "at least one",
            ),
            (
                vec![track(vec![key(0, 1.0)]), track(vec![key(1, 1.0)])],
                "twice",
            ),
        ];
        for (tracks, want) in cases {
            let e = Animation::new(12, tracks, "--animate").expect_err(want);
            assert!(e.to_string().contains(want), "{e} (wanted {want})");
        }
        assert!(Animation::new(0, Vec::new(), "--animate").is_err());
        for bad in ["kd:0", "spin:0:1", "kd:a:1", "position:0:1", "kd:0:1:2"] {
            let e = parse_linear(bad, 5).expect_err(bad);
            assert!(e.to_string().contains("--animate"), "{e}");
        }
        let t = parse_linear("gamma_s:4:8", 5).expect("gamma_s");
        assert_eq!(t.channel, Channel::GammaS);
    }

    #[test]
    fn frames_apply_fabric_and_camera_tracks() {
        let frames = 5;
        let a = Animation::new(
            frames,
            vec![
                Track::linear(Channel::Kd, frames, 0.0, 1.0),
                Track::linear(Channel::Orbit, frames, 0.0, 90.0),
                Track::linear(Channel::Fov, frames, 40.0, 20.0),
            ],
            "test",
        )
        .expect("animation");
        let f = a.fabric_at(&Fabric::from(Scattering::linen_plain()), 2);
        assert_eq!(f.threads[0].kd, 0.5);
        let base = Camera {
            eye: Vec3::new(0.0, 0.0, 2.0),
            target: Vec3::ZERO,
            fov_y_deg: 40.0,
        };
        let c = a.camera_at(&base, 4);
        // An eye at azimuth 90 degrees (+Z) orbited by 90 moves to azimuth 0 (+X).
        assert!(
            (c.eye - Vec3::new(2.0, 0.0, 0.0)).length() < 1e-5,
            "{:?}",
            c.eye
        );
        assert_eq!(c.fov_y_deg, 20.0);
        assert!(a
            .check(&[Fabric::from(Scattering::linen_plain())], Some(&base))
            .is_ok());
        let e = a.check(&[], None).expect_err("no camera");
        assert!(e.to_string().contains("camera"), "{e}");
        let wide = Animation::new(
            frames,
            vec![Track::linear(Channel::Fov, frames, 40.0, 200.0)],
            "test",
        )
        .expect("animation");
        let e = wide.check(&[], Some(&base)).expect_err("fov 200");
        assert!(e.to_string().contains("frame 4"), "{e}");
    }
}
