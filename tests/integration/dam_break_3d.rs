//! The 3D dam break (Lobovsky et al. 2014; docs/physics.md §10) at small resolutions: with
//! free-slip walls the column spans the tank's width, so the flow is the 2D dam break extruded
//! along z (every z layer the same, w = 0); its front follows the 2D run of the same section,
//! the ledger closes, and bad input names its key.

use deltasph::cases::dam_break_3d::DamBreak3dGeometry;
use deltasph::cases::gravity::interpolate;
use deltasph::cases::registry::{CaseConfig, load};
use deltasph::io::config::parse_override;

use crate::common::{config, run, table};

#[test]
fn the_free_slip_box_keeps_the_flow_two_dimensional() {
    let CaseConfig::DamBreak3d(cfg) = config("dam_break_3d", &["resolution=8", "threads=2"]) else {
        panic!("not the 3D dam break")
    };
    let geo: DamBreak3dGeometry = cfg.geometry();
    let [nx, ny, nz] = geo.cells();
    let mut sim = cfg.simulation().unwrap();
    let e0 = sim.ledger.e_tot();
    let e_m0 = sim.ledger.energies.e_m();
    // before the impact on the downstream wall (t√(g/H) ≈ 2.4)
    sim.run_to(1.5).unwrap();
    // the simulation keeps its particles in its own (cell-sorted) order: match every particle to
    // the one of the first z layer (z = Δx/2) at the same (x, y)
    let p = &sim.particles;
    assert_eq!(p.len(), nx * ny * nz);
    let dx = geo.dx();
    let first: Vec<usize> = (0..p.len()).filter(|&q| p.pos[q][2] < dx).collect();
    assert_eq!(first.len(), nx * ny);
    let (mut dpos, mut dvel, mut wmax): (f64, f64, f64) = (0.0, 0.0, 0.0);
    let mut moved: f64 = 0.0;
    for q in 0..p.len() {
        let xy = |k: usize| (p.pos[k][0] - p.pos[q][0]).hypot(p.pos[k][1] - p.pos[q][1]);
        let m = *first
            .iter()
            .min_by(|&&a, &&b| xy(a).total_cmp(&xy(b)))
            .unwrap();
        dpos = dpos.max(xy(m));
        for a in 0..2 {
            dvel = dvel.max((p.vel[q][a] - p.vel[m][a]).abs());
        }
        wmax = wmax.max(p.vel[q][2].abs());
        // and z stays on its layer (k + ½)Δx
        let k = (p.pos[q][2] / dx).floor();
        dpos = dpos.max((p.pos[q][2] - (k + 0.5) * dx).abs());
        moved = moved.max(p.vel[q][0].abs());
    }
    // the flow has developed (the front moves at ~2√(gH)) and stayed z-invariant to round-off
    assert!(moved > 1.0, "{moved}");
    assert!(
        dpos < 1e-11 && dvel < 1e-10 && wmax < 1e-10,
        "{dpos:e} {dvel:e} {wmax:e}"
    );
    // the ledger before the impact: E_tot at time-integration level
    let drift = (sim.ledger.e_tot() - e0) / e_m0;
    assert!(drift.abs() < 1e-5, "{drift:e}");
}

#[test]
fn the_front_follows_the_2d_dam_break_of_the_same_section() {
    let d3 = tempfile::tempdir().unwrap();
    let d2 = tempfile::tempdir().unwrap();
    run(
        "dam_break_3d",
        &["resolution=10", "t_end=2.2", "threads=2"],
        d3.path(),
    );
    // the same section in 2D: a column 2H × H in a tank 5.3667H long, Δx = H/10, the same c0
    // (20√(gH)) and CFL
    run(
        "dam_break",
        &[
            "column_width=2",
            "column_height=1",
            &format!("tank_length={}", 1610.0 / 300.0),
            "resolution=20",
            "cfl=0.5",
            "t_end=2.2",
            "threads=2",
        ],
        d2.path(),
    );
    let (p3, p2) = (
        table(&d3.path().join("probes.csv")),
        table(&d2.path().join("probes.csv")),
    );
    let front2 = |t: f64| interpolate(&p2["t"], &p2["front_x"], t).unwrap();
    let mut worst: f64 = 0.0;
    for (&t, &x) in p3["t"].iter().zip(&p3["front_x"]) {
        if t > 0.2 && t < 2.1 {
            worst = worst.max((x / front2(t) - 1.0).abs());
        }
    }
    // the 2D and 3D kernels discretise the same 2D flow differently; at this resolution the
    // fronts agree to 1.3e-3 (measured) up to t√(g/H) = 2.1, just before the impact
    assert!(worst < 5e-3, "front 3D vs 2D: {worst:e}");
    // the ledger closes on every row
    let e = table(&d3.path().join("energy.csv"));
    let e_m0 = e["E_m"][0];
    for (k, et) in e["E_tot"].iter().enumerate() {
        assert!(
            (et - e["E_tot"][0]).abs() < 1e-4 * e_m0,
            "row {k}: E_tot moved {:e} E_m0",
            (et - e["E_tot"][0]) / e_m0
        );
    }
}

#[test]
fn bad_3d_dam_break_input_names_the_key() {
    let o = |s: &[&str]| -> Vec<_> { s.iter().map(|x| parse_override(x).unwrap()).collect() };
    let e = load("dam_break_3d", &o(&["W=0.5"])).unwrap_err().message;
    assert!(e.contains("unknown") && e.contains("W"), "{e}");
    let e = load("dam_break_3d", &o(&["resolution=1"]))
        .unwrap_err()
        .message;
    assert!(e.contains("`resolution`"), "{e}");
    let e = load("dam_break_3d", &o(&["H=-1"])).unwrap_err().message;
    assert!(e.contains("`H`"), "{e}");
    // an odd resolution put the last particle layer on the side wall at z = 0.5H (resolution 5:
    // 238 reflections of 150 particles by t√(g/H) = 0.3, and the run "completed")
    let e = load("dam_break_3d", &o(&["resolution=5"]))
        .unwrap_err()
        .message;
    assert!(e.contains("`resolution`") && e.contains("even"), "{e}");
    assert!(load("dam_break_3d", &o(&["resolution=6"])).is_ok());
    let e = load("dam_break_3d", &o(&["slip=rough"]))
        .unwrap_err()
        .message;
    assert!(e.contains("`slip`") && e.contains("free"), "{e}");
}

#[test]
fn a_3d_tank_described_by_the_user_reproduces_the_built_in_case() {
    // cases/tank_3d.toml is dam_break_3d written by hand (at dx = 1/8 here)
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/cases/tank_3d.toml");
    run(file, &["dx=0.125", "t_end=1"], a.path());
    run("dam_break_3d", &["resolution=8", "t_end=1"], b.path());
    let (x, y) = (
        std::fs::read(a.path().join("energy.csv")).unwrap(),
        std::fs::read(b.path().join("energy.csv")).unwrap(),
    );
    assert!(
        x == y,
        "the described 3D tank differs from the built-in case"
    );
    // the same sensors give the same pressures; the gauge sees the surface in its column
    let (pa, pb) = (
        table(&a.path().join("probes.csv")),
        table(&b.path().join("probes.csv")),
    );
    assert_eq!(pa["p_S1"], pb["p_S1"]);
    assert_eq!(pa["p_S4"], pb["p_S4"]);
    let eta = &pa["eta_x2.5"];
    assert!(eta[0].is_nan(), "x = 2.5 is dry at the start: {}", eta[0]);
    assert!(eta.iter().any(|e| e.is_finite() && *e > 0.0));
    // `deltasph plot` draws the probes: pressures in one figure, the gauge in another
    let figs = deltasph::plot::plot_run(a.path()).unwrap();
    for f in ["pressure_probes.png", "probes.png"] {
        assert!(figs.iter().any(|p| p.ends_with(f)), "{f} not in {figs:?}");
    }
}

#[test]
fn bad_3d_tank_descriptions_name_the_entry_and_what_is_allowed() {
    let dir = tempfile::tempdir().unwrap();
    let head = "case = \"tank\"\ndimension = 3\ndx = 0.1\n";
    let block = "[[fluid]]\nx = [0.0, 1.0]\ny = [0.0, 1.0]\nz = [0.0, 1.0]\n";
    for (body, needle) in [
        // a 2D gravity in a 3D tank
        (
            format!("{head}gravity = [0.0, -1.0]\n{block}"),
            "`gravity`: 2 components (allowed: 3",
        ),
        // a block without z
        (
            format!("{head}[[fluid]]\nx = [0.0, 1.0]\ny = [0.0, 1.0]\n"),
            "z is missing",
        ),
        // a 2D wall normal
        (
            format!("{head}{block}[[wall]]\nnormal = [0.0, -1.0]\nat = 0.0\n"),
            "`wall` 1: 2 components",
        ),
        // an oblique normal
        (
            format!("{head}{block}[[wall]]\nnormal = [0.0, -1.0, 1.0]\nat = 0.0\n"),
            "oblique walls are not supported",
        ),
        // a block behind a side wall (a corner with z < 0)
        (
            format!(
                "{head}[[fluid]]\nx = [0.0, 1.0]\ny = [0.0, 1.0]\nz = [-0.5, 1.0]\n[[wall]]\nnormal = [0.0, 0.0, -1.0]\nat = 0.0\n"
            ),
            "behind `wall` 1",
        ),
        // overlapping blocks in 3D
        (
            format!("{head}{block}[[fluid]]\nx = [0.5, 1.5]\ny = [0.5, 1.5]\nz = [0.5, 1.5]\n"),
            "overlap",
        ),
        // a gauge without z
        (
            format!("{head}{block}[[gauge]]\nname = \"g\"\nx = 0.5\n"),
            "`gauge` 1: z is missing",
        ),
        (
            format!("case = \"tank\"\ndimension = 4\n{block}"),
            "(allowed: 2 or 3)",
        ),
        // a probe behind the floor, a gauge behind a side wall: they would read 0 / NaN
        (
            format!(
                "{head}{block}[[wall]]\nnormal = [0.0, -1.0, 0.0]\nat = 0.0\n[[probe]]\nname = \"p\"\nat = [0.5, -0.1, 0.5]\n"
            ),
            "`probe` 1 (\"p\"): at = [0.5, -0.1, 0.5] is behind `wall` 1",
        ),
        (
            format!(
                "{head}{block}[[wall]]\nnormal = [0.0, 0.0, 1.0]\nat = 1.0\n[[gauge]]\nname = \"g\"\nx = 0.5\nz = 1.5\n"
            ),
            "`gauge` 1 (\"g\"): its column is behind `wall` 1",
        ),
    ] {
        let f = dir.path().join("t3.toml");
        std::fs::write(&f, &body).unwrap();
        let e = load(f.to_str().unwrap(), &[]).unwrap_err().message;
        assert!(e.contains(needle) && e.contains("t3.toml"), "{e}\n{body}");
    }
    // blocks side by side along z do not overlap
    let f = dir.path().join("ok.toml");
    std::fs::write(
        &f,
        format!("{head}{block}[[fluid]]\nx = [0.0, 1.0]\ny = [0.0, 1.0]\nz = [1.0, 2.0]\n"),
    )
    .unwrap();
    let cfg = load(f.to_str().unwrap(), &[]).unwrap();
    assert_eq!(cfg.dimension(), 3);
}
