//! Solids by fixed ghost particles in the application (docs/physics.md §17): the trapezoidal
//! tank of `cases/trapezoid.toml` at rest with the hydrostatic pressure on its floor and its
//! sloped wall, the dam break against a wall with `boundary = "ghost"` beside the mirror walls'
//! (the arrival at the wall, the budget), the solids' force columns, and the refusals of
//! bad `[[solid]]` tables naming the file, the line and the key.

use deltasph::cases::registry::load;

use crate::common::{run, table};

const TRAPEZOID: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/cases/trapezoid.toml");

/// The mean of `col` over the rows with t ≥ `from`.
fn mean_after(t: &[f64], col: &[f64], from: f64) -> f64 {
    mean_between(t, col, from, f64::INFINITY)
}

/// The mean of `col` over the rows with `from` ≤ t ≤ `to`.
fn mean_between(t: &[f64], col: &[f64], from: f64, to: f64) -> f64 {
    let v: Vec<f64> = t
        .iter()
        .zip(col)
        .filter(|(t, _)| **t >= from && **t <= to)
        .map(|(_, v)| *v)
        .collect();
    v.iter().sum::<f64>() / v.len() as f64
}

/// The trapezoid at H/Δx = `n` to `t_end`: the mean floor and slope pressures over the last
/// quarter against ρ0 g (η − y) of the mean settled surface η, and the particles put back.
fn trapezoid(n: usize, t_end: f64) -> (f64, f64, u64) {
    let dir = tempfile::tempdir().unwrap();
    let (dx, te) = (format!("dx={}", 1.0 / n as f64), format!("t_end={t_end}"));
    let s = run(TRAPEZOID, &[&dx, &te], dir.path());
    assert_eq!(s.status, "completed");
    let pr = table(&dir.path().join("probes.csv"));
    let from = 0.75 * t_end;
    let eta = mean_after(&pr["t"], &pr["eta"], from);
    let floor = mean_after(&pr["t"], &pr["p_floor"], from) / eta - 1.0;
    let slope = mean_after(&pr["t"], &pr["p_slope"], from) / (eta - 0.5) - 1.0;
    // the solid's force: the fluid's weight on the floor and the slope (all of it: the
    // fluid rests on the solid), within the pressure's error
    let wf = table(&dir.path().join("wall_forces.csv"));
    let fy = mean_after(&wf["t"], &wf["tank_fy"], from);
    let weight = s.particles as f64 * dx_mass(n);
    assert!(
        (fy / -weight - 1.0).abs() < 0.03,
        "solid's fy {fy} vs weight {weight}"
    );
    (floor, slope, s.wall_reflections)
}

/// The mass of one particle of the trapezoid (ρ0 = 1, Δx² per particle).
fn dx_mass(n: usize) -> f64 {
    (1.0 / n as f64).powi(2)
}

#[test]
fn the_trapezoidal_tank_stays_hydrostatic_at_its_sloped_wall() {
    let (floor, slope, back) = trapezoid(15, 8.0);
    assert!(floor.abs() < 0.02, "floor pressure off by {floor}");
    assert!(slope.abs() < 0.03, "slope pressure off by {slope}");
    assert_eq!(back, 0, "particles put back");
}

#[test]
#[ignore = "slow tier: the trapezoid at H/Δx = 30 to t√(g/H) = 20 (about 30 s)"]
fn the_trapezoidal_tank_at_the_stated_resolution() {
    let (floor, slope, back) = trapezoid(30, 20.0);
    assert!(floor.abs() < 0.01, "floor pressure off by {floor}");
    assert!(slope.abs() < 0.02, "slope pressure off by {slope}");
    assert_eq!(back, 0, "particles put back");
}

/// One dam break against a wall at H/Δx = `n` with either boundary to t√(g/H) = 5: its summary,
/// the time P1 (0.2667H) first reads more than 0.05ρ0gH, and wall_forces.csv's header.
fn dam_break_wall(n: usize, boundary: &str) -> (deltasph::run::Summary, f64, Vec<String>) {
    let dir = tempfile::tempdir().unwrap();
    let res = format!("resolution={n}");
    let b = format!("boundary=\"{boundary}\"");
    let s = run("dam_break_wall", &[&res, &b, "t_end=5"], dir.path());
    assert_eq!(s.status, "completed");
    let pr = table(&dir.path().join("probes.csv"));
    let arrival = pr["t"]
        .iter()
        .zip(&pr["p_P1"])
        .find(|(_, p)| **p > 0.05)
        .map(|(t, _)| *t)
        .expect("the water reaches P1");
    let text = std::fs::read_to_string(dir.path().join("wall_forces.csv")).unwrap();
    let header = text
        .lines()
        .next()
        .unwrap()
        .split(',')
        .map(String::from)
        .collect();
    (s, arrival, header)
}

#[test]
fn the_dam_break_against_a_wall_of_ghosts_closes_its_budget() {
    let (g, ghost, header) = dam_break_wall(20, "ghost");
    let (m, mirror, _) = dam_break_wall(20, "mirror");
    // the same flow: the surge reaches the wall at the same time
    assert!(
        (ghost - mirror).abs() < 0.1,
        "arrival at P1 {ghost} with ghosts vs {mirror}"
    );
    // the budget with the ghosts' P_s and P̂_s: E_tot kept through the impact (the mirror
    // walls kept 2e-5 to t = 8 at this resolution, the ghosts 5e-4)
    assert!(
        g.e_tot_drift_over_e_m0.abs() < 2e-3,
        "{}",
        g.e_tot_drift_over_e_m0
    );
    assert!(
        m.e_tot_drift_over_e_m0.abs() < 2e-4,
        "{}",
        m.e_tot_drift_over_e_m0
    );
    assert!(header.iter().any(|h| h == "tank_fx") && header.iter().any(|h| h == "tank_mz"));
}

#[test]
#[ignore = "slow tier: the dam break against a wall of ghosts at H/Δx = 40 to t√(g/H) = 6 (about 100 s)"]
fn the_dam_break_against_a_wall_of_ghosts_keeps_its_p1_reading() {
    // a regression guard, not an agreement: the ghosts read 0.547ρ0gH at P1 (0.2667H) over
    // 3.5 ≤ t√(g/H) ≤ 5.5, the mirror walls 0.387; 2D codes read 0.36–0.38 there and meet the
    // experiment's ≈ 0.55 near 0.2H (docs/physics.md §10), where the ghosts read 0.781: their
    // wall pressure is ~0.2ρ0gH above the 2D codes' at both heights, open in docs/validation.md
    let dir = tempfile::tempdir().unwrap();
    let set = ["resolution=40", "boundary=\"ghost\"", "t_end=6"];
    let s = run("dam_break_wall", &set, dir.path());
    assert_eq!(s.status, "completed");
    assert!(
        s.e_tot_drift_over_e_m0.abs() < 1e-4,
        "{}",
        s.e_tot_drift_over_e_m0
    );
    let pr = table(&dir.path().join("probes.csv"));
    let p1 = mean_between(&pr["t"], &pr["p_P1"], 3.5, 5.5);
    assert!((p1 / 0.55 - 1.0).abs() < 0.1, "P1 plateau {p1}");
}

#[test]
fn bad_solid_tables_name_the_file_the_line_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let head = "case = \"tank\"\ndx = 0.1\n[[fluid]]\nx = [0.0, 1.0]\ny = [0.0, 1.0]\n";
    let tank = "polygon = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]\n";
    for (body, needle) in [
        // clockwise around the fluid of a tank
        (
            format!(
                "{head}[[solid]]\nname = \"t\"\ninside = true\npolygon = [[0.0, 0.0], [0.0, 2.0], [2.0, 2.0], [2.0, 0.0]]\n"
            ),
            "solid",
        ),
        // edges that cross
        (
            format!(
                "{head}[[solid]]\nname = \"t\"\ninside = true\npolygon = [[0.0, 0.0], [2.0, 2.0], [2.0, 0.0], [0.0, 2.0]]\n"
            ),
            "cross",
        ),
        // two tanks
        (
            format!(
                "{head}[[solid]]\nname = \"a\"\ninside = true\n{tank}[[solid]]\nname = \"b\"\ninside = true\n{tank}"
            ),
            "more than one",
        ),
        // a name that is not plain
        (
            format!("{head}[[solid]]\nname = \"a b\"\ninside = true\n{tank}"),
            "invalid name",
        ),
        // a probe in the solid
        (
            format!(
                "{head}[[solid]]\nname = \"t\"\ninside = true\n{tank}[[probe]]\nname = \"p\"\nat = [1.0, -0.5]\n"
            ),
            "inside a `solid`",
        ),
        // with a periodic axis
        (
            format!(
                "periodic = [true, false]\ndomain = [[0.0, 1.0], [0.0, 2.0]]\n{head}[[solid]]\nname = \"t\"\ninside = true\n{tank}"
            ),
            "periodic",
        ),
    ] {
        let f = dir.path().join("s.toml");
        std::fs::write(&f, &body).unwrap();
        let e = load(f.to_str().unwrap(), &[]).unwrap_err().message;
        assert!(e.contains(needle), "{e}\n{body}");
        assert!(e.contains("s.toml"), "{e}");
    }
}
