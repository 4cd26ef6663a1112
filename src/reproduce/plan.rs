//! The plan of a study: its runs by what they are ([`Run`], the configuration of each:
//! [`Plan::run`]) and its figures by what they draw from which runs ([`figure`]), from which the
//! runs a figure needs follow. Drawing is `draw.rs`; running the runs, `mod.rs`.

use anyhow::bail;

/// One run of a study.
#[derive(Clone, Debug)]
pub(super) struct RunSpec {
    pub(super) name: String,
    pub(super) case: &'static str,
    pub(super) sets: Vec<String>,
    pub(super) particles_csv: bool,
    pub(super) snapshots: Vec<f64>,
}

/// Which of the paper's studies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Study {
    /// Sec. V: the oscillating drop, figures 1–10 (+ RK4 vs symplectic).
    Drop,
    /// Sec. VI: the impact of two patches, figures 11–16 (+ the aspect-ratio study).
    Impact,
    /// Our 3D extension of Sec. V: figures 2, 3 and 5 for the 3D drop.
    Drop3d,
    /// Our 3D extension of Sec. VI: figures 12 and 13 for the impact of two cubes.
    Impact3d,
}

impl Study {
    pub fn parse(s: &str) -> anyhow::Result<Self> {
        match s {
            "drop" => Ok(Study::Drop),
            "impact" => Ok(Study::Impact),
            "drop3d" => Ok(Study::Drop3d),
            "impact3d" => Ok(Study::Impact3d),
            other => bail!("unknown study `{other}` (allowed: drop, impact, drop3d, impact3d)"),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Study::Drop => "drop",
            Study::Impact => "impact",
            Study::Drop3d => "drop3d",
            Study::Impact3d => "impact3d",
        }
    }

    /// The 2D study whose figures a 3D study redraws.
    pub(super) fn plane(self) -> Study {
        match self {
            Study::Drop | Study::Drop3d => Study::Drop,
            Study::Impact | Study::Impact3d => Study::Impact,
        }
    }

    pub(super) fn is_3d(self) -> bool {
        matches!(self, Study::Drop3d | Study::Impact3d)
    }

    /// The figure ids of the study (0 is our own addition).
    pub fn figures(self) -> Vec<u32> {
        match self {
            Study::Drop => (0..=10).collect(),
            Study::Impact => std::iter::once(0).chain(11..=16).collect(),
            Study::Drop3d => vec![2, 3, 5],
            Study::Impact3d => vec![12, 13],
        }
    }
}

/// Instants (in L/U) of the impact's pressure snapshots (Fig. 11).
pub(super) const IMPACT_SNAPSHOTS: [f64; 4] = [0.02, 0.1, 0.4, 1.5];

/// One of the three resolutions of a study (R/Δx or L/Δx = 50, 100, 200, or the quick /4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Res {
    Lo,
    Mid,
    Hi,
}

impl Res {
    pub(super) fn index(self) -> usize {
        self as usize
    }

    pub(super) fn label(self) -> &'static str {
        ["lo", "mid", "hi"][self.index()]
    }
}

/// A0/B of the elongation study (Fig. 4; A0/B = 1 is the resolution study's finest run).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Elongation {
    Half,
    ThreeHalves,
    Two,
}

impl Elongation {
    pub(super) fn label(self) -> &'static str {
        match self {
            Elongation::Half => "0.5",
            Elongation::ThreeHalves => "1.5",
            Elongation::Two => "2",
        }
    }
}

/// L/H of our aspect-ratio study (L/H = 1 is the δ-SPH impact at the middle resolution).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Aspect {
    Half,
    Two,
}

impl Aspect {
    pub(super) fn value(self) -> f64 {
        match self {
            Aspect::Half => 0.5,
            Aspect::Two => 2.0,
        }
    }

    pub(super) fn label(self) -> &'static str {
        match self {
            Aspect::Half => "0.5",
            Aspect::Two => "2",
        }
    }
}

/// One run of a study, by what it is; its directory is `runs/NAME` ([`Run::name`]: `delta_hi`,
/// `elong_0.5`, `istd_mid`, …). A figure names its runs by these values, so a misspelt run
/// does not compile.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Run {
    /// δ-SPH, A0/B = 1: the resolution study (12 periods).
    Delta(Res),
    /// δ-SPH at the finest resolution, other A0/B (3 periods).
    Elong(Elongation),
    /// Standard SPH at CFL = 2 (6 periods).
    Std2(Res),
    /// Standard SPH at CFL = 0.1 (1 period), RK4 and the symplectic scheme.
    Std01(Res),
    Sym01(Res),
    /// The impact to tU/L = 3, L/H = 1, Ma = 0.01: δ-SPH, standard SPH (CFL 0.1), α-SPH.
    IDelta(Res),
    IStd(Res),
    IAlpha(Res),
    /// Our aspect-ratio study: δ-SPH at the middle resolution, another L/H.
    IAspect(Aspect),
}

impl Run {
    /// The run's directory under `runs/` (the names of the committed studies).
    pub(super) fn name(self) -> String {
        let (kind, which) = match self {
            Run::Delta(r) => ("delta", r.label()),
            Run::Elong(e) => ("elong", e.label()),
            Run::Std2(r) => ("std2", r.label()),
            Run::Std01(r) => ("std01", r.label()),
            Run::Sym01(r) => ("sym01", r.label()),
            Run::IDelta(r) => ("idelta", r.label()),
            Run::IStd(r) => ("istd", r.label()),
            Run::IAlpha(r) => ("ialpha", r.label()),
            Run::IAspect(a) => ("iaspect", a.label()),
        };
        format!("{kind}_{which}")
    }
}

/// The plan of a study.
pub(super) struct Plan {
    pub(super) study: Study,
    pub(super) quick: bool,
    /// The three resolutions (R/Δx or L/Δx: 50, 100, 200 or the quick /4).
    pub(super) res: [u32; 3],
}

impl Plan {
    pub(super) fn new(study: Study, quick: bool) -> Self {
        // 3D: N grows as the cube of the resolution (R/Δx = 30: 113k particles)
        let res = match (study.is_3d(), quick) {
            (false, true) => [12, 25, 50],
            (false, false) => [50, 100, 200],
            (true, true) => [6, 8, 10],
            (true, false) => [10, 20, 30],
        };
        Self { study, quick, res }
    }

    /// The duration in periods, full and `--quick` (a third, but whole half-periods: E_C
    /// oscillates with period T/2, so its growth is read at multiples of T/2).
    pub(super) fn periods(&self, full: f64, quick: f64) -> String {
        let p = match (self.study.is_3d(), self.quick) {
            (false, false) => full,
            (false, true) => quick,
            // 3D: 3 periods (1 with --quick)
            (true, false) => 3.0,
            (true, true) => 1.0,
        };
        format!("periods={p}")
    }

    pub(super) fn run(&self, run: Run) -> RunSpec {
        let r = |k: Res| format!("resolution={}", self.res[k.index()]);
        let mut sets: Vec<String> = Vec::new();
        let mut particles_csv = false;
        let mut snapshots = Vec::new();
        let mut case = "oscillating_drop";
        match run {
            Run::Delta(k) => {
                sets.extend([r(k), "scheme=delta".into(), self.periods(12.0, 4.0)]);
                particles_csv = k == Res::Mid;
            }
            Run::Elong(e) => {
                sets.extend([
                    r(Res::Hi),
                    "scheme=delta".into(),
                    format!("A0={}", e.label()),
                    self.periods(3.0, 1.0),
                ]);
            }
            Run::Std2(k) => {
                sets.extend([r(k), "scheme=standard".into(), "cfl=2".into()]);
                sets.push(self.periods(6.0, 2.0));
            }
            Run::Std01(k) | Run::Sym01(k) => {
                sets.extend([r(k), "scheme=standard".into(), "cfl=0.1".into()]);
                sets.push(self.periods(1.0, 0.5));
                if matches!(run, Run::Sym01(_)) {
                    sets.push("integrator=symplectic".into());
                }
            }
            Run::IDelta(k) | Run::IStd(k) | Run::IAlpha(k) => {
                case = "patch_impact";
                let scheme = match run {
                    Run::IDelta(_) => "delta",
                    Run::IStd(_) => "standard",
                    _ => "alpha",
                };
                sets.extend([r(k), format!("scheme={scheme}"), "t_end=3".into()]);
                // standard SPH at CFL 0.1, as the paper's drop: at the default 0.5 its
                // particle-scale pressure noise is damped by RK4 itself (E_tot −9% by tU/L = 3 at
                // L/Δx = 25, −8.5% at 100), which hides the E_m → E_C transfer of Fig. 15; at
                // 0.1 E_tot closes to 5e-5 and the lost E_m is found in E_C, as the paper says
                if scheme == "standard" {
                    sets.push("cfl=0.1".into());
                }
                if k == Res::Mid && scheme != "alpha" {
                    snapshots = IMPACT_SNAPSHOTS.to_vec();
                }
            }
            Run::IAspect(a) => {
                case = "patch_impact";
                // H = 2L or L/2 must be whole rows of particles (the analytic loss is that of
                // L/H): the middle resolution rounded down to an even L/Δx (--quick: 25 → 24)
                let even = self.res[Res::Mid.index()] / 2 * 2;
                sets.extend([
                    format!("resolution={even}"),
                    "scheme=delta".into(),
                    "t_end=3".into(),
                ]);
                sets.push(format!("H={}", 1.0 / a.value()));
            }
        }
        if self.study.is_3d() {
            case = match case {
                "oscillating_drop" => "oscillating_drop_3d",
                _ => "patch_impact_3d",
            };
            // the impact of cubes to tU/L = 3 (1 with --quick)
            if self.quick && case == "patch_impact_3d" {
                sets.retain(|s| s != "t_end=3");
                sets.push("t_end=1".into());
            }
            snapshots.clear();
            particles_csv = false;
        }
        RunSpec {
            name: run.name(),
            case,
            sets,
            particles_csv,
            snapshots,
        }
    }
}

/// What to plot from a run.
#[derive(Clone, Copy)]
pub(super) enum Quantity {
    EmRel,
    EcRel,
    QDelta,
    EtotRel,
    A,
    AExact,
    /// E_m/E_m0.
    EmRatio,
    /// The impact's analytic E_m/E_m0 (probes.csv).
    EmExact,
    /// The 3D drop's stretched semi-axis c (z) and its ODE value.
    C,
    CExact,
}

impl Quantity {
    pub(super) fn column(self) -> (&'static str, bool) {
        match self {
            Quantity::EmRel => ("E_m", false),
            Quantity::EcRel => ("E_c", false),
            Quantity::QDelta => ("Q_delta", false),
            Quantity::EtotRel => ("E_tot", false),
            Quantity::A => ("a", true),
            Quantity::AExact => ("a_exact", true),
            Quantity::EmRatio => ("E_m", false),
            Quantity::EmExact => ("E_m_exact", true),
            Quantity::C => ("c", true),
            Quantity::CExact => ("c_exact", true),
        }
    }
}

pub(super) struct Curve {
    pub(super) label: String,
    pub(super) run: Run,
    pub(super) q: Quantity,
    pub(super) dashed: bool,
}

pub(super) fn curve(label: &str, run: Run, q: Quantity) -> Curve {
    Curve {
        label: label.into(),
        run,
        q,
        dashed: false,
    }
}

/// How a figure is drawn, with the runs it reads.
pub(super) enum Figure {
    /// A line chart of quantities of runs against time: its file (PNG and CSV), title, y label.
    Lines {
        file: &'static str,
        title: String,
        ylabel: &'static str,
        curves: Vec<Curve>,
    },
    /// Fig. 1: the particles of a run at its start and its end.
    Particles(Run),
    /// Fig. 11: pressure snapshots, δ-SPH in the upper half and standard SPH in the lower.
    Pressure { delta: Run, standard: Run },
    /// Our aspect-ratio study: E_m/E_m0 at the end of runs of several L/H.
    Aspect([(Run, f64); 3]),
}

impl Figure {
    /// The runs whose particle files (final table, snapshots) the figure draws.
    pub(super) fn particle_runs(&self) -> Vec<Run> {
        match self {
            Figure::Particles(r) => vec![*r],
            Figure::Pressure { delta, standard } => vec![*delta, *standard],
            _ => Vec::new(),
        }
    }

    /// The runs the figure reads, each once, in the order it names them.
    pub(super) fn runs(&self) -> Vec<Run> {
        let all: Vec<Run> = match self {
            Figure::Lines { curves, .. } => curves.iter().map(|c| c.run).collect(),
            Figure::Particles(r) => vec![*r],
            Figure::Pressure { delta, standard } => vec![*delta, *standard],
            Figure::Aspect(points) => points.iter().map(|(r, _)| *r).collect(),
        };
        let mut runs = Vec::new();
        for r in all {
            if !runs.contains(&r) {
                runs.push(r);
            }
        }
        runs
    }
}

/// The figures of the studies: what each one draws from which runs (the table the study runs
/// and draws from).
pub(super) fn figure(plan: &Plan, fig: u32) -> anyhow::Result<Figure> {
    if plan.study.is_3d() && !plan.study.figures().contains(&fig) {
        bail!("no figure {fig} in the {} study", plan.study.name());
    }
    match plan.study.plane() {
        Study::Impact => impact_figure(plan, fig),
        _ => drop_figure(plan, fig),
    }
}

/// A line chart of `curves`: its file (PNG and CSV), title and y label.
fn lines(file: &'static str, title: String, ylabel: &'static str, curves: Vec<Curve>) -> Figure {
    Figure::Lines {
        file,
        title,
        ylabel,
        curves,
    }
}

/// [`curve`], dashed (an analytic reference, or the second of a pair).
fn dashed(label: &str, run: Run, q: Quantity) -> Curve {
    Curve {
        dashed: true,
        ..curve(label, run, q)
    }
}

/// What the titles of `plan`'s figures end with: the dimension and `--quick`, if either.
fn title_suffix(plan: &Plan) -> &'static str {
    match (plan.study.is_3d(), plan.quick) {
        (false, false) => "",
        (false, true) => " (quick)",
        (true, false) => " (3D)",
        (true, true) => " (3D, quick)",
    }
}

/// `q` of `run` at the study's three resolutions, each labelled with its R/Δx (L/Δx).
fn by_resolution(plan: &Plan, run: fn(Res) -> Run, q: Quantity) -> Vec<Curve> {
    [Res::Lo, Res::Mid, Res::Hi]
        .into_iter()
        .map(|k| {
            let r = plan.res[k.index()];
            let label = match plan.study.plane() {
                Study::Impact => format!("L/Δx = {r}"),
                _ => format!("R/Δx = {r}"),
            };
            curve(&label, run(k), q)
        })
        .collect()
}

/// `curves` and the incompressible E_m/E_m0 (the pressure-impulse plateau) of `run`.
fn with_plateau(mut curves: Vec<Curve>, run: Run) -> Vec<Curve> {
    curves.push(dashed(
        "incompressible (pressure impulse)",
        run,
        Quantity::EmExact,
    ));
    curves
}

/// The energy components of `run` (E_M, E_C, Q_δ, E_tot over E_M0).
fn energy_components(run: Run) -> Vec<Curve> {
    use Quantity::*;
    vec![
        curve("E_M/E_M0 − 1", run, EmRel),
        curve("(E_C − E_C0)/E_M0", run, EcRel),
        curve("Q_δ/E_M0", run, QDelta),
        curve("(E_tot − E_tot0)/E_M0", run, EtotRel),
    ]
}

/// The figures of the impact studies (Sec. VI: 11–16 and our aspect-ratio study 0; in 3D 12
/// and 13).
fn impact_figure(plan: &Plan, fig: u32) -> anyhow::Result<Figure> {
    use Quantity::*;
    use Res::*;
    let hi = plan.res[Hi.index()];
    let q = title_suffix(plan);
    Ok(match (plan.study, fig) {
        (Study::Impact, 11) => Figure::Pressure {
            delta: Run::IDelta(Mid),
            standard: Run::IStd(Mid),
        },
        (Study::Impact, 0) => Figure::Aspect([
            (Run::IAspect(Aspect::Half), 0.5),
            (Run::IDelta(Mid), 1.0),
            (Run::IAspect(Aspect::Two), 2.0),
        ]),
        (Study::Impact3d, 12) => lines(
            "fig12_impact3d_e_m_delta",
            format!("Fig. 12 in 3D: mechanical energy, δ-SPH, cubes{q}"),
            "E_M / E_M0",
            with_plateau(by_resolution(plan, Run::IDelta, EmRatio), Run::IDelta(Hi)),
        ),
        (Study::Impact3d, _) => lines(
            "fig13_impact3d_q_delta",
            format!("Fig. 13 in 3D: Q_δ, δ-SPH, cubes{q}"),
            "Q_δ / E_M0",
            by_resolution(plan, Run::IDelta, QDelta),
        ),
        (Study::Impact, 12) => lines(
            "fig12_impact_e_m_delta",
            format!("Fig. 12: mechanical energy, δ-SPH{q}"),
            "E_M / E_M0",
            with_plateau(by_resolution(plan, Run::IDelta, EmRatio), Run::IDelta(Hi)),
        ),
        (Study::Impact, 13) => lines(
            "fig13_impact_q_delta",
            format!("Fig. 13: Q_δ, δ-SPH{q}"),
            "Q_δ / E_M0",
            by_resolution(plan, Run::IDelta, QDelta),
        ),
        (Study::Impact, 14) => lines(
            "fig14_impact_energy",
            format!("Fig. 14: energy components, δ-SPH, L/Δx = {hi}{q}"),
            "energy / E_M0",
            energy_components(Run::IDelta(Hi)),
        ),
        (Study::Impact, 15) => lines(
            "fig15_impact_e_m_standard",
            format!("Fig. 15: mechanical energy, standard SPH{q}"),
            "E_M / E_M0",
            with_plateau(by_resolution(plan, Run::IStd, EmRatio), Run::IStd(Hi)),
        ),
        (Study::Impact, 16) => lines(
            "fig16_impact_e_m_alpha",
            format!("Fig. 16: mechanical energy, α-SPH (α = 0.01){q}"),
            "E_M / E_M0",
            with_plateau(by_resolution(plan, Run::IAlpha, EmRatio), Run::IAlpha(Hi)),
        ),
        _ => bail!("no figure {fig} in the impact study"),
    })
}

/// The figures of the drop studies (Sec. V: 1–10 and our RK4 against symplectic 0; in 3D 2, 3
/// and 5).
fn drop_figure(plan: &Plan, fig: u32) -> anyhow::Result<Figure> {
    use Quantity::*;
    use Res::*;
    let [lo, mid, hi] = plan.res;
    let q = title_suffix(plan);
    Ok(match (plan.study, fig) {
        (Study::Drop3d, 2) => lines(
            "fig02_semi_axes_3d",
            format!("Fig. 2 in 3D: semi-axes a(t) (x) and c(t) (z), δ-SPH, R/Δx = {hi}{q}"),
            "semi-axis / R",
            vec![
                curve("a, δ-SPH", Run::Delta(Hi), A),
                dashed("a, analytic", Run::Delta(Hi), AExact),
                curve("c, δ-SPH", Run::Delta(Hi), C),
                dashed("c, analytic", Run::Delta(Hi), CExact),
            ],
        ),
        (_, 1) => Figure::Particles(Run::Delta(Mid)),
        (_, 2) => lines(
            "fig02_semi_axis",
            format!("Fig. 2: semi-axis a(t), δ-SPH, R/Δx = {hi}{q}"),
            "a / R",
            vec![
                curve("δ-SPH", Run::Delta(Hi), A),
                dashed("analytic", Run::Delta(Hi), AExact),
            ],
        ),
        (_, 3) => lines(
            "fig03_energy",
            format!("Fig. 3: energy components, δ-SPH, R/Δx = {hi}{q}"),
            "energy / E_M0",
            energy_components(Run::Delta(Hi)),
        ),
        (_, 4) => lines(
            "fig04_q_delta_elongation",
            format!("Fig. 4: Q_δ for several A0/B, δ-SPH, R/Δx = {hi}{q}"),
            "Q_δ / E_M0",
            vec![
                curve("A0/B = 0.5", Run::Elong(Elongation::Half), QDelta),
                curve("A0/B = 1", Run::Delta(Hi), QDelta),
                curve("A0/B = 1.5", Run::Elong(Elongation::ThreeHalves), QDelta),
                curve("A0/B = 2", Run::Elong(Elongation::Two), QDelta),
            ],
        ),
        (_, 5) => lines(
            "fig05_e_m_resolution",
            format!("Fig. 5: mechanical energy, δ-SPH{q}"),
            "E_M/E_M0 − 1",
            by_resolution(plan, Run::Delta, EmRel),
        ),
        (_, 6) => lines(
            "fig06_e_c_resolution",
            format!("Fig. 6: compressible energy, δ-SPH{q}"),
            "(E_C − E_C0)/E_M0",
            by_resolution(plan, Run::Delta, EcRel),
        ),
        (_, 7) => lines(
            "fig07_standard_e_m",
            format!("Fig. 7: mechanical energy, standard SPH, CFL = 2, R/Δx = {hi}{q}"),
            "E_M/E_M0 − 1",
            vec![curve("standard SPH", Run::Std2(Hi), EmRel)],
        ),
        (_, 8) => lines(
            "fig08_standard_e_tot",
            format!("Fig. 8: total energy, standard SPH, CFL = 2{q}"),
            "(E_tot − E_tot0)/E_M0",
            by_resolution(plan, Run::Std2, EtotRel),
        ),
        (_, 9) => lines(
            "fig09_standard_cfl01",
            format!("Fig. 9: standard SPH, CFL = 0.1, R/Δx = {mid}{q}"),
            "energy / E_M0",
            vec![
                curve("E_M/E_M0 − 1", Run::Std01(Mid), EmRel),
                curve("(E_C − E_C0)/E_M0", Run::Std01(Mid), EcRel),
                curve("(E_tot − E_tot0)/E_M0", Run::Std01(Mid), EtotRel),
            ],
        ),
        (_, 10) => lines(
            "fig10_standard_cfl01_e_c",
            format!("Fig. 10: compressible energy, standard SPH, CFL = 0.1{q}"),
            "(E_C − E_C0)/E_M0",
            by_resolution(plan, Run::Std01, EcRel),
        ),
        (_, 0) => lines(
            "fig00_drop_rk4_vs_symplectic",
            format!("Standard SPH, CFL = 0.1, R/Δx = {lo}: RK4 vs symplectic{q}"),
            "energy / E_M0",
            vec![
                curve("(E_C − E_C0)/E_M0, RK4", Run::Std01(Lo), EcRel),
                dashed("(E_C − E_C0)/E_M0, symplectic", Run::Sym01(Lo), EcRel),
                curve("E_M/E_M0 − 1, RK4", Run::Std01(Lo), EmRel),
                dashed("E_M/E_M0 − 1, symplectic", Run::Sym01(Lo), EmRel),
                curve("(E_tot − E_tot0)/E_M0, RK4", Run::Std01(Lo), EtotRel),
            ],
        ),
        _ => bail!("no figure {fig} in the drop study"),
    })
}
