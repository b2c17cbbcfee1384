//! The sweep's knobs: one setting of the SG method ([`Setting`]) and the values each knob
//! takes ([`Knobs`]), one knob varied at a time around the default setting.

use serde::Serialize;

use crate::config::{FitConfig, LambdaPhiMode, Pieces, ShadeConfig};
use crate::error::{Error, Result};
use crate::fabric::{Fabric, FresnelMode};
use crate::passes::monte_carlo::Sampling;

/// One setting of the SG method's knobs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Setting {
    /// Lobe count J.
    pub lobes: usize,
    /// Quadrature intervals.
    pub intervals: u32,
    /// The quadrature's pieces.
    pub pieces: Pieces,
    /// Table width (lambda samples).
    pub table_width: u32,
    /// Table height (u samples).
    pub table_height: u32,
    /// How lambda_phi is formed and the table read.
    pub lambda_phi: LambdaPhiMode,
    /// Fit-grid width.
    pub fit_grid: u32,
    /// Adam steps of the fit.
    pub fit_steps: u32,
    /// Tangent samples per curved thread of a full-model fabric (0: the fabric's own; the
    /// reference keeps the fabric's own, so this knob measures the SG frame's sampling of
    /// the curves).
    pub tangent_samples: u32,
    /// Fresnel of the SG frame: `Some(true)` exact (its polynomial), `Some(false)` Schlick,
    /// `None` the fabric's own (the reference keeps the fabric's own).
    pub exact_fresnel: Option<bool>,
    /// Points per lobe of the SG frame's visibility rule for masking and reweighting
    /// (docs/method.md §6.3; the reference evaluates both exactly).
    pub visibility_points: u32,
}

impl Default for Setting {
    /// The default setting: 10 lobes, 2 intervals of quadratic pieces, a 128 x 64 table, the
    /// default fit.
    fn default() -> Self {
        let fit = FitConfig::default();
        let shade = ShadeConfig::default();
        Setting {
            lobes: 10,
            intervals: shade.intervals,
            pieces: shade.pieces,
            table_width: 128,
            table_height: 64,
            lambda_phi: LambdaPhiMode::default(),
            fit_grid: fit.grid_width,
            fit_steps: fit.steps,
            tangent_samples: 0,
            exact_fresnel: None,
            visibility_points: shade.visibility_points,
        }
    }
}

impl Setting {
    /// The paper's quadrature (4 linear intervals) at the default setting otherwise.
    pub fn paper_quadrature() -> Self {
        Setting {
            intervals: 4,
            pieces: Pieces::Linear,
            ..Setting::default()
        }
    }

    /// The fabric the SG frame renders at this setting: `base` with the tangent-sample and
    /// Fresnel overrides.
    pub fn fabric(&self, base: &Fabric) -> Fabric {
        let mut f = base.clone();
        if self.tangent_samples > 0 {
            f.tangent_samples = self.tangent_samples;
        }
        if let Some(exact) = self.exact_fresnel {
            f.fresnel = if exact {
                FresnelMode::Exact
            } else {
                FresnelMode::Schlick
            };
        }
        f
    }

    pub(super) fn fit_config(&self) -> FitConfig {
        FitConfig {
            lobes: self.lobes,
            grid_width: self.fit_grid,
            steps: self.fit_steps,
            ..FitConfig::default()
        }
    }

    pub(super) fn key(&self) -> String {
        format!("{self:?}")
    }

    pub(super) fn fit_key(&self) -> (usize, u32, u32) {
        (self.lobes, self.fit_grid, self.fit_steps)
    }
}

/// Which values each knob takes (one knob varied at a time around [`Setting::default`]).
#[derive(Clone, Debug)]
pub struct Knobs {
    /// Lobe counts J.
    pub lobes: Vec<usize>,
    /// Quadrature intervals.
    pub intervals: Vec<u32>,
    /// The quadrature's pieces.
    pub pieces: Vec<Pieces>,
    /// Table sizes.
    pub tables: Vec<(u32, u32)>,
    /// lambda_phi modes.
    pub lambda_phi: Vec<LambdaPhiMode>,
    /// Fit-grid widths.
    pub fit_grid: Vec<u32>,
    /// Fit Adam steps.
    pub fit_steps: Vec<u32>,
    /// Settings with several knobs changed at once.
    pub combined: Vec<Setting>,
    /// Tangent samples per curved thread (full-model fabrics; the paper's take one).
    pub tangent_samples: Vec<u32>,
    /// Fresnel modes (true: exact).
    pub fresnel: Vec<bool>,
    /// Points per lobe of the visibility rule (full-model fabrics with masking or
    /// reweighting).
    pub visibility_points: Vec<u32>,
    /// Monte Carlo samples per pixel.
    pub samples: Vec<u32>,
    /// Monte Carlo strategies, each at every sample count.
    pub sampling: Vec<Sampling>,
}

impl Knobs {
    /// The full sweep.
    pub fn full() -> Self {
        let p = Setting::default();
        let with = |lobes, intervals, (table_width, table_height)| Setting {
            lobes,
            intervals,
            table_width,
            table_height,
            ..p
        };
        Knobs {
            lobes: vec![1, 2, 4, 8, 10, 16, 32, 64],
            intervals: vec![1, 2, 4, 8, 16],
            pieces: vec![Pieces::Linear],
            tables: vec![(32, 16), (64, 32), (128, 64), (256, 128)],
            lambda_phi: LambdaPhiMode::ALL.to_vec(),
            fit_grid: vec![32, 64, 128],
            fit_steps: vec![0, 50, 150, 400],
            combined: vec![
                Setting::paper_quadrature(),
                with(4, 2, (64, 32)),
                with(8, 2, (64, 32)),
                with(16, 8, (128, 64)),
                with(32, 8, (256, 128)),
                with(64, 16, (256, 128)),
            ],
            tangent_samples: vec![1, 2, 4, 8, 16, 32],
            fresnel: vec![false, true],
            visibility_points: vec![4, 8, 16, 32, 64, 128],
            samples: (0..=12).map(|k| 1u32 << k).collect(),
            sampling: Sampling::ALL.to_vec(),
        }
    }

    /// The race against Monte Carlo (`--race`) at the sizes users render: the default
    /// setting, the paper's quadrature, the knobs that trade time for error most (lobes,
    /// intervals) and two combinations, Monte Carlo up to 1024 samples (extrapolated beyond
    /// along 1/sqrt(N)).
    pub fn race() -> Self {
        let p = Setting::default();
        Knobs {
            lobes: vec![4, 10, 16, 32],
            intervals: vec![2, 4, 8],
            pieces: Vec::new(),
            tables: Vec::new(),
            lambda_phi: Vec::new(),
            fit_grid: Vec::new(),
            fit_steps: Vec::new(),
            combined: vec![
                Setting::paper_quadrature(),
                Setting {
                    lobes: 16,
                    intervals: 8,
                    ..p
                },
                Setting {
                    lobes: 32,
                    intervals: 8,
                    ..p
                },
            ],
            tangent_samples: Vec::new(),
            fresnel: Vec::new(),
            visibility_points: Vec::new(),
            samples: (0..=5).map(|k| 1u32 << (2 * k)).collect(),
            sampling: Sampling::ALL.to_vec(),
        }
    }

    /// A small subset (`--quick`).
    pub fn quick() -> Self {
        Knobs {
            lobes: vec![1, 4, 10],
            intervals: vec![1, 4],
            pieces: vec![Pieces::Linear],
            tables: vec![(64, 32), (128, 64)],
            lambda_phi: LambdaPhiMode::ALL.to_vec(),
            fit_grid: vec![128],
            fit_steps: vec![0, 150],
            combined: Vec::new(),
            tangent_samples: vec![2],
            fresnel: vec![true],
            visibility_points: vec![16],
            samples: vec![1, 16, 256],
            sampling: Sampling::ALL.to_vec(),
        }
    }

    /// The SG knobs a sweep can vary, by the names of the CSV's `knob` column (Monte
    /// Carlo's is `samples`).
    pub const NAMES: [&'static str; 11] = [
        "lobes",
        "intervals",
        "pieces",
        "table",
        "lambda_phi",
        "fit_grid",
        "fit_steps",
        "combined",
        "tangent_samples",
        "fresnel",
        "visibility_points",
    ];

    /// These knobs with only the SG knobs named in `names` varied (of [`Knobs::NAMES`]);
    /// the default setting and Monte Carlo stay.
    pub fn only(mut self, names: &[String]) -> Result<Self> {
        for n in names {
            if !Self::NAMES.contains(&n.as_str()) {
                return Err(Error::usage(format!(
                    "invalid --knobs {n:?}: the SG knobs are {}",
                    Self::NAMES.join(", ")
                )));
            }
        }
        let keep = |name: &str| names.iter().any(|n| n == name);
        fn clear_unless<T>(keep: bool, values: &mut Vec<T>) {
            if !keep {
                values.clear();
            }
        }
        clear_unless(keep("lobes"), &mut self.lobes);
        clear_unless(keep("intervals"), &mut self.intervals);
        clear_unless(keep("pieces"), &mut self.pieces);
        clear_unless(keep("table"), &mut self.tables);
        clear_unless(keep("lambda_phi"), &mut self.lambda_phi);
        clear_unless(keep("fit_grid"), &mut self.fit_grid);
        clear_unless(keep("fit_steps"), &mut self.fit_steps);
        clear_unless(keep("combined"), &mut self.combined);
        clear_unless(keep("tangent_samples"), &mut self.tangent_samples);
        clear_unless(keep("fresnel"), &mut self.fresnel);
        clear_unless(keep("visibility_points"), &mut self.visibility_points);
        Ok(self)
    }

    /// Every (knob, value, setting) of the sweep, the default setting in every knob's series.
    pub fn points(&self) -> Vec<(String, String, Setting)> {
        let p = Setting::default();
        let mut out = vec![("default".to_string(), "default".to_string(), p)];
        for &v in &self.lobes {
            out.push(("lobes".into(), v.to_string(), Setting { lobes: v, ..p }));
        }
        for &v in &self.intervals {
            let s = Setting { intervals: v, ..p };
            out.push(("intervals".into(), v.to_string(), s));
        }
        for &v in &self.pieces {
            let s = Setting { pieces: v, ..p };
            out.push(("pieces".into(), v.name().into(), s));
        }
        for &(w, h) in &self.tables {
            let s = Setting {
                table_width: w,
                table_height: h,
                ..p
            };
            out.push(("table".into(), format!("{w}x{h}"), s));
        }
        for &v in &self.lambda_phi {
            let s = Setting { lambda_phi: v, ..p };
            out.push(("lambda_phi".into(), v.name().into(), s));
        }
        for &v in &self.fit_grid {
            out.push((
                "fit_grid".into(),
                v.to_string(),
                Setting { fit_grid: v, ..p },
            ));
        }
        for &v in &self.fit_steps {
            let s = Setting { fit_steps: v, ..p };
            out.push(("fit_steps".into(), v.to_string(), s));
        }
        for s in &self.combined {
            let value = format!(
                "J{} K{}{} {}x{}",
                s.lobes,
                s.intervals,
                match s.pieces {
                    Pieces::Quadratic => "",
                    Pieces::Linear => " linear",
                },
                s.table_width,
                s.table_height
            );
            out.push(("combined".into(), value, *s));
        }
        for &v in &self.tangent_samples {
            let s = Setting {
                tangent_samples: v,
                ..p
            };
            out.push(("tangent_samples".into(), v.to_string(), s));
        }
        for &v in &self.fresnel {
            let s = Setting {
                exact_fresnel: Some(v),
                ..p
            };
            let name = if v { "exact" } else { "schlick" };
            out.push(("fresnel".into(), name.into(), s));
        }
        for &v in &self.visibility_points {
            let s = Setting {
                visibility_points: v,
                ..p
            };
            out.push(("visibility_points".into(), v.to_string(), s));
        }
        out
    }
}
