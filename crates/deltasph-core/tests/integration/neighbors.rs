//! Neighbour search against the O(N²) brute force.

use deltasph_core::Vector;
use deltasph_core::neighbors::{BuildPositions, CellGrid, NeighborList, brute_force_pairs};

/// Deterministic pseudo-random numbers (splitmix64), so the tests need no RNG crate.
fn rng(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_add(0x9E3779B97F4A7C15);
    let mut z = *seed;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

fn sorted_lists<const D: usize>(nl: &NeighborList<D>) -> Vec<Vec<u32>> {
    (0..nl.len())
        .map(|i| {
            let mut v = nl.of(i).to_vec();
            v.sort_unstable();
            v
        })
        .collect()
}

#[test]
fn random_cloud_2d_matches_brute_force() {
    let mut s = 1;
    let radius = 0.1;
    let mut pos: Vec<Vector<2>> = (0..1500)
        .map(|_| Vector([rng(&mut s) * 1.3 - 0.2, rng(&mut s) * 0.7]))
        .collect();
    // particles exactly on cell faces (multiples of the radius) and at the domain edges
    for k in 0..40 {
        pos.push(Vector([k as f64 * radius * 0.25, 0.3]));
        pos.push(Vector([0.5, k as f64 * radius * 0.5 - 0.05]));
    }
    pos.push(Vector([-0.2, 0.0]));
    pos.push(Vector([1.1, 0.7]));
    pos.push(Vector([1.1, 0.0]));
    // an exact duplicate and a pair exactly at the radius (excluded: the test is r < radius)
    pos.push(pos[3]);
    pos.push(Vector([0.3, 0.3 + radius]));
    let nl = NeighborList::build(&pos, radius, 0.0).unwrap();
    assert_eq!(sorted_lists(&nl), brute_force_pairs(&pos, radius));
    assert!(nl.pairs() > 0);
}

#[test]
fn random_cloud_3d_with_skin_matches_brute_force() {
    let mut s = 7;
    let pos: Vec<Vector<3>> = (0..800)
        .map(|_| Vector([rng(&mut s), rng(&mut s) * 0.5, rng(&mut s) * 2.0]))
        .collect();
    let nl = NeighborList::build(&pos, 0.12, 0.03).unwrap();
    assert_eq!(sorted_lists(&nl), brute_force_pairs(&pos, 0.15));
}

#[test]
fn lattice_on_cell_faces() {
    // a lattice whose spacing divides the cell size: many particles exactly on faces
    let dx = 0.05;
    let mut pos = Vec::new();
    for i in 0..30 {
        for j in 0..30 {
            pos.push(Vector([i as f64 * dx, j as f64 * dx]));
        }
    }
    for radius in [0.1, 0.1000001, 0.2] {
        let nl = NeighborList::build(&pos, radius, 0.0).unwrap();
        assert_eq!(
            sorted_lists(&nl),
            brute_force_pairs(&pos, radius),
            "radius {radius}"
        );
    }
}

#[test]
fn skin_check_detects_motion() {
    let pos: Vec<Vector<2>> = (0..10).map(|i| Vector([i as f64 * 0.1, 0.0])).collect();
    let mut nl = NeighborList::build(&pos, 0.2, 0.04).unwrap();
    assert!(nl.covers(&pos));
    let mut moved = pos.clone();
    moved[4][0] += 0.019;
    assert!(nl.covers(&moved));
    // one particle moving relative to all others: covered up to the skin
    moved[4][0] += 0.002;
    assert!(
        nl.covers(&moved),
        "a relative motion of 0.021 < skin is still covered"
    );
    moved[4][0] += 0.02;
    assert!(
        !nl.covers(&moved),
        "a relative motion of 0.041 > skin is not"
    );
    // the whole cloud translated rigidly by more than the skin: still covered (no relative
    // motion), up to the far-pair bound 2(R) − cutoff = 0.28 for 2 max|Δ|
    let shifted: Vec<Vector<2>> = pos.iter().map(|p| *p + Vector([0.1, 0.05])).collect();
    assert!(nl.covers(&shifted));
    let far: Vec<Vector<2>> = pos.iter().map(|p| *p + Vector([0.15, 0.0])).collect();
    assert!(!nl.covers(&far));
    assert!(!nl.covers(&pos[..9]));
}

/// Soundness of the relative-motion test: whenever `covers` says yes, the list holds every
/// pair closer than the cutoff (brute force), for smooth flows, shears, rotations, jitter and
/// a fast jet crossing the cloud; and it does say yes for the smooth ones.
#[test]
fn covers_is_sound_under_many_motions() {
    let mut s = 11;
    let pos: Vec<Vector<2>> = (0..1200)
        .map(|_| Vector([rng(&mut s) * 1.0, rng(&mut s) * 0.6]))
        .collect();
    let (cutoff, skin) = (0.05, 0.015);
    let mut nl = NeighborList::build(&pos, cutoff, skin).unwrap();
    let mut said_yes = 0;
    let mut smooth_yes = 0;
    for step in 1..=60 {
        let t = step as f64 * 0.004;
        let motions: Vec<(&str, Vec<Vector<2>>)> = vec![
            (
                "rotation",
                pos.iter()
                    .map(|p| {
                        let (c, sn) = ((3.0 * t).cos(), (3.0 * t).sin());
                        Vector([c * p[0] - sn * p[1], sn * p[0] + c * p[1]])
                    })
                    .collect(),
            ),
            (
                "stretch",
                pos.iter()
                    .map(|p| Vector([p[0] * (1.0 + t), p[1] / (1.0 + t)]))
                    .collect(),
            ),
            (
                "jitter",
                pos.iter()
                    .map(|p| {
                        Vector([
                            p[0] + t * (rng(&mut s) - 0.5),
                            p[1] + t * (rng(&mut s) - 0.5),
                        ])
                    })
                    .collect(),
            ),
            (
                "jet",
                pos.iter()
                    .enumerate()
                    .map(|(i, p)| {
                        if i % 97 == 0 {
                            *p + Vector([30.0 * t, 0.0])
                        } else {
                            *p
                        }
                    })
                    .collect(),
            ),
        ];
        for (name, moved) in motions {
            if nl.covers(&moved) {
                said_yes += 1;
                let max_disp = moved
                    .iter()
                    .zip(&pos)
                    .map(|(a, b)| (*a - *b).norm())
                    .fold(0.0, f64::max);
                // accepted beyond the classic Verlet bound: only the relative test can
                if (name == "rotation" || name == "stretch") && max_disp > skin / 2.0 {
                    smooth_yes += 1;
                }
                let reference = brute_force_pairs(&moved, cutoff);
                for i in 0..moved.len() {
                    let have = nl.of(i);
                    for &j in &reference[i] {
                        assert!(have.contains(j), "{name} t={t}: pair ({i}, {j}) missing");
                    }
                }
            }
        }
    }
    assert!(
        smooth_yes >= 4,
        "smooth motions beyond skin/2 accepted {smooth_yes} times ({said_yes} in all)"
    );
}

#[test]
fn sort_order_is_a_permutation_grouped_by_cell() {
    let mut s = 3;
    let pos: Vec<Vector<2>> = (0..500)
        .map(|_| Vector([rng(&mut s), rng(&mut s)]))
        .collect();
    let g = CellGrid::new(&pos, 0.1).unwrap();
    let mut o = g.order().to_vec();
    o.sort_unstable();
    assert_eq!(o, (0..500u32).collect::<Vec<_>>());
}

#[test]
fn non_finite_position_is_an_error() {
    let mut pos: Vec<Vector<2>> = (0..100).map(|i| Vector([i as f64 * 0.01, 0.0])).collect();
    pos.push(Vector([1e12, 1e12]));
    assert!(
        CellGrid::new(&pos, 0.02).is_ok(),
        "a far outlier is clamped, not an error"
    );
    pos.push(Vector([f64::NAN, 0.0]));
    assert!(CellGrid::new(&pos, 0.02).is_err());
}

#[test]
fn far_outliers_are_clamped_into_edge_cells_and_still_found() {
    // a lattice plus a few splash particles far away, two of them close to each other
    let mut pos: Vec<Vector<2>> = Vec::new();
    for i in 0..40 {
        for j in 0..40 {
            pos.push(Vector([i as f64 * 0.01, j as f64 * 0.01]));
        }
    }
    pos.push(Vector([50.0, 0.2]));
    pos.push(Vector([50.015, 0.205]));
    pos.push(Vector([-30.0, 80.0]));
    pos.push(Vector([0.2, 0.405]));
    let g = CellGrid::new(&pos, 0.025).unwrap();
    let cells: usize = g.dims().iter().product();
    assert!(cells < 16 * pos.len() + 4096, "grid of {cells} cells");
    let nl = NeighborList::build(&pos, 0.025, 0.0).unwrap();
    assert_eq!(sorted_lists(&nl), brute_force_pairs(&pos, 0.025));
}

/// Every SIMD level builds the same list, in the same order, as the baseline sweeps, and the
/// baseline matches the brute force (2D and 3D; clustered and sparse particles, duplicates).
#[test]
fn every_level_builds_the_same_list() {
    use deltasph_core::scheme::Level;
    let mut s = 5;
    let mut pos2: Vec<Vector<2>> = (0..3000)
        .map(|_| Vector([rng(&mut s) * 0.8, rng(&mut s) * 0.5]))
        .collect();
    pos2.extend((0..50).map(|k| Vector([0.4 + 1e-4 * k as f64, 0.2])));
    pos2.push(pos2[7]);
    let pos3: Vec<Vector<3>> = (0..2000)
        .map(|_| Vector([rng(&mut s) * 0.4, rng(&mut s) * 0.4, rng(&mut s) * 0.3]))
        .collect();
    let lists = |l: Level| {
        let mut a = NeighborList::default();
        a.rebuild_at(l, &pos2, 0.04, 0.01).unwrap();
        let mut b = NeighborList::default();
        b.rebuild_at(l, &pos3, 0.06, 0.01).unwrap();
        (
            (0..a.len()).map(|i| a.of(i).to_vec()).collect::<Vec<_>>(),
            (0..b.len()).map(|i| b.of(i).to_vec()).collect::<Vec<_>>(),
        )
    };
    let (base2, base3) = lists(Level::Baseline);
    let sorted = |v: &Vec<Vec<u32>>| {
        v.iter()
            .map(|l| {
                let mut l = l.clone();
                l.sort_unstable();
                l
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(sorted(&base2), brute_force_pairs(&pos2, 0.05));
    assert_eq!(sorted(&base3), brute_force_pairs(&pos3, 0.07));
    for level in Level::available() {
        let (l2, l3) = lists(level);
        assert!(l2 == base2 && l3 == base3, "{level:?} list differs");
    }
}

/// Each particle's neighbours inside the cutoff (at the build positions) come first, the skin
/// shell after, each part in the sweep's order (the passes skip whole blocks of the shell that
/// are outside the support): checked for every level, in 2D and 3D, in both storage formats.
#[test]
fn the_skin_shell_comes_last_in_every_list() {
    use deltasph_core::scheme::Level;
    let mut s = 23;
    let pos2: Vec<Vector<2>> = (0..4000)
        .map(|_| Vector([rng(&mut s) * 0.9, rng(&mut s) * 0.6]))
        .collect();
    // > 2¹⁶ particles in random index order: stored with absolute indices
    let mut shuffled: Vec<Vector<2>> = (0..300 * 250)
        .map(|k| {
            let (a, b) = ((k / 250) as f64, (k % 250) as f64);
            Vector([
                (a + 0.3 * rng(&mut s)) * 0.01,
                (b + 0.3 * rng(&mut s)) * 0.01,
            ])
        })
        .collect();
    for k in (1..shuffled.len()).rev() {
        let j = (rng(&mut s) * (k + 1) as f64) as usize;
        shuffled.swap(k, j.min(k));
    }
    let pos3: Vec<Vector<3>> = (0..2000)
        .map(|_| Vector([rng(&mut s) * 0.4, rng(&mut s) * 0.4, rng(&mut s) * 0.3]))
        .collect();
    fn check<const D: usize>(nl: &NeighborList<D>, pos: &[Vector<D>], cutoff: f64) -> usize {
        let mut shells = 0;
        for i in 0..nl.len() {
            let inside: Vec<bool> = nl
                .of(i)
                .into_iter()
                .map(|j| (pos[j as usize] - pos[i]).norm() < cutoff)
                .collect();
            let first_out = inside.iter().position(|&x| !x).unwrap_or(inside.len());
            assert!(
                inside[first_out..].iter().all(|&x| !x),
                "particle {i}: a neighbour inside the cutoff after the shell: {inside:?}"
            );
            shells += inside.len() - first_out;
        }
        shells
    }
    for level in Level::available() {
        for (p, cutoff, narrow) in [(&pos2, 0.04, true), (&shuffled, 0.02, false)] {
            let mut nl = NeighborList::default();
            nl.rebuild_at(level, p, cutoff, 0.3 * cutoff).unwrap();
            assert_eq!(nl.is_narrow(), narrow);
            assert!(check(&nl, p, cutoff) > 1000, "{level:?}: no shell to order");
        }
        let mut nl = NeighborList::default();
        nl.rebuild_at(level, &pos3, 0.06, 0.015).unwrap();
        assert!(
            check(&nl, &pos3, 0.06) > 1000,
            "{level:?}: no shell to order (3D)"
        );
    }
}

/// A cloud whose indices are shuffled (neighbours far apart in memory, spans > 2¹⁶) is stored
/// with absolute indices; the same cloud sorted by cell with 16-bit offsets. Both hold the
/// brute-force neighbours (checked on a sample of particles against all others).
#[test]
fn wide_and_narrow_storage_hold_the_same_pairs() {
    let mut s = 17;
    let (nx, ny, dx) = (400usize, 200usize, 0.01);
    let mut pos: Vec<Vector<2>> = Vec::with_capacity(nx * ny);
    for a in 0..nx {
        for b in 0..ny {
            pos.push(Vector([
                (a as f64 + 0.3 * rng(&mut s)) * dx,
                (b as f64 + 0.3 * rng(&mut s)) * dx,
            ]));
        }
    }
    // Fisher–Yates shuffle
    for k in (1..pos.len()).rev() {
        let j = (rng(&mut s) * (k + 1) as f64) as usize;
        pos.swap(k, j.min(k));
    }
    let (cutoff, skin) = (0.02, 0.006);
    let wide = NeighborList::build(&pos, cutoff, skin).unwrap();
    assert!(
        !wide.is_narrow(),
        "a shuffled cloud of 80k particles should need u32 indices"
    );
    let order = CellGrid::new(&pos, cutoff + skin).unwrap().order().to_vec();
    let sorted: Vec<Vector<2>> = order.iter().map(|&o| pos[o as usize]).collect();
    let narrow = NeighborList::build(&sorted, cutoff, skin).unwrap();
    assert!(narrow.is_narrow());
    assert_eq!(wide.pairs(), narrow.pairs());
    let r2 = (cutoff + skin).powi(2);
    for k in 0..150 {
        let m = (k * 997) % sorted.len();
        let i = order[m] as usize; // the same particle in both clouds
        let mut truth: Vec<u32> = (0..pos.len())
            .filter(|&j| j != i && (pos[j] - pos[i]).norm2() < r2)
            .map(|j| j as u32)
            .collect();
        truth.sort_unstable();
        let mut got = wide.of(i).to_vec();
        got.sort_unstable();
        assert_eq!(got, truth, "wide list of particle {i}");
        let mut got_n: Vec<u32> = narrow
            .of(m)
            .into_iter()
            .map(|j| order[j as usize])
            .collect();
        got_n.sort_unstable();
        assert_eq!(got_n, truth, "narrow list of particle {i}");
    }
}

/// A large 3D cloud sorted by cell whose candidate indices span more than 2¹⁶ (the cell layers
/// above and below are ~73k indices away) cannot use one 16-bit base per particle: it is stored
/// with row bases, holds exactly the list of absolute indices (same neighbours, same order) and
/// the brute-force neighbours; a shuffled cloud falls back to absolute indices.
#[test]
fn a_large_3d_cloud_is_stored_with_row_bases() {
    use deltasph_core::neighbors::ListFormat;
    use deltasph_core::scheme::Level;
    let mut s = 23;
    let (nx, ny, nz, dx) = (200usize, 200usize, 6usize, 1.0);
    let mut pos: Vec<Vector<3>> = Vec::with_capacity(nx * ny * nz);
    for c in 0..nz {
        for b in 0..ny {
            for a in 0..nx {
                pos.push(Vector([
                    (a as f64 + 0.3 * rng(&mut s)) * dx,
                    (b as f64 + 0.3 * rng(&mut s)) * dx,
                    (c as f64 + 0.3 * rng(&mut s)) * dx,
                ]));
            }
        }
    }
    let (cutoff, skin) = (1.5, 0.3);
    let order = CellGrid::new(&pos, cutoff + skin).unwrap().order().to_vec();
    let sorted: Vec<Vector<3>> = order.iter().map(|&o| pos[o as usize]).collect();
    let rows = NeighborList::build(&sorted, cutoff, skin).unwrap();
    assert_eq!(rows.format(), ListFormat::Rows);
    // the gaps (asked for): the same list in less memory
    let mut gaps = NeighborList::default();
    gaps.force_format(Some(ListFormat::Gaps));
    gaps.rebuild(&sorted, cutoff, skin).unwrap();
    assert_eq!(gaps.format(), ListFormat::Gaps);
    assert!(gaps.heap_bytes() < rows.heap_bytes());
    let mut wide = NeighborList::default();
    wide.force_format(Some(ListFormat::Wide));
    wide.rebuild(&sorted, cutoff, skin).unwrap();
    assert_eq!(wide.format(), ListFormat::Wide);
    assert_eq!(rows.pairs(), wide.pairs());
    for level in Level::available() {
        for format in [ListFormat::Rows, ListFormat::Gaps] {
            let mut at = NeighborList::default();
            at.force_format(Some(format));
            at.rebuild_at(level, &sorted, cutoff, skin).unwrap();
            assert_eq!(at.format(), format);
            for i in 0..sorted.len() {
                assert!(
                    at.of(i).into_iter().eq(wide.of(i)),
                    "particle {i}: the {format:?} list ({level:?}) differs"
                );
            }
        }
    }
    // a narrow list is refused where it cannot hold the spans, even when asked for
    let mut asked = NeighborList::default();
    asked.force_format(Some(ListFormat::Narrow));
    asked.rebuild(&sorted, cutoff, skin).unwrap();
    assert_eq!(asked.format(), ListFormat::Rows);
    let r2 = (cutoff + skin).powi(2);
    for k in 0..100 {
        let i = (k * 2399) % sorted.len();
        let mut truth: Vec<u32> = (0..sorted.len())
            .filter(|&j| j != i && (sorted[j] - sorted[i]).norm2() < r2)
            .map(|j| j as u32)
            .collect();
        truth.sort_unstable();
        let mut got = rows.of(i).to_vec();
        got.sort_unstable();
        assert_eq!(got, truth, "particle {i}");
    }
    // unsorted (lattice order: a row of cells holds particles of two lattice planes, 40k
    // indices apart): absolute indices
    // indices (the gaps, asked for, hold it too, with absolute escapes)
    let unsorted = NeighborList::build(&pos, cutoff, skin).unwrap();
    assert_eq!(unsorted.format(), ListFormat::Wide);
    assert_eq!(unsorted.pairs(), rows.pairs());
    let mut unsorted_gaps = NeighborList::default();
    unsorted_gaps.force_format(Some(ListFormat::Gaps));
    unsorted_gaps.rebuild(&pos, cutoff, skin).unwrap();
    assert_eq!(unsorted_gaps.format(), ListFormat::Gaps);
    for i in (0..pos.len()).step_by(97) {
        assert!(
            unsorted_gaps.of(i).into_iter().eq(unsorted.of(i)),
            "particle {i}"
        );
    }
}

/// The gap code round-trips every kind of step: 1–15 in a nibble, up to 2¹⁶ + 15 in five,
/// anything else (a step back, a far row, 0 and u32::MAX themselves) as an absolute index.
#[test]
fn gap_streams_round_trip() {
    use deltasph_core::neighbors::{GapStream, encode_gaps};
    let cases: Vec<Vec<u32>> = vec![
        vec![],
        vec![0],
        vec![14],
        vec![15],
        vec![u32::MAX],
        vec![0, 1, 16, 31, 32, 47, 48 + 0xfffe, 48 + 0xfffe + 0xffff + 16],
        vec![
            5,
            4,
            3,
            100_000,
            100_001,
            100_001 + 15,
            100_001 + 30,
            7,
            u32::MAX - 1,
            u32::MAX,
        ],
        (0..1000u32)
            .map(|k| k * k % 7919 + (k / 3) * 40_000)
            .collect(),
        // runs of small steps broken by escapes at every phase of the nibbles
        (0..997u32)
            .scan(0u32, |j, k| {
                *j += if k % 7 == 3 { 20 + k } else { 1 + k % 15 };
                Some(*j)
            })
            .collect(),
    ];
    for js in &cases {
        for pad in [false, true] {
            // a stream that starts after another one (bytes appended, a fresh byte each)
            let mut bytes = Vec::new();
            if pad {
                encode_gaps(&[3, 9, 200], &mut bytes);
            }
            let start = bytes.len();
            encode_gaps(js, &mut bytes);
            let mut s = GapStream::new(&bytes[start..]);
            let back: Vec<u32> = js.iter().map(|_| s.next_index()).collect();
            assert_eq!(&back, js);
            // four at a time (the passes' blocks), the rest one by one
            let mut s = GapStream::new(&bytes[start..]);
            let mut back = Vec::new();
            for _ in 0..js.len() / 4 {
                back.extend(s.next4());
            }
            back.extend((0..js.len() % 4).map(|_| s.next_index()));
            assert_eq!(&back, js);
        }
    }
    // one nibble per small step: 1000 steps of 1 take 500 bytes
    let mut bytes = Vec::new();
    encode_gaps(&(0..1000u32).map(|k| k + 1).collect::<Vec<_>>(), &mut bytes);
    assert_eq!(bytes.len(), 500);
}

/// The look-ahead test is the plain test at the positions a step of τ would reach:
/// `covers_ahead_in(pos, (vel, τ))` = `covers(pos + τ vel)`, for τ from 0 to past the list's
/// life; and a list still covering `pos` can already fail ahead.
#[test]
fn covers_ahead_is_covers_at_the_advanced_positions() {
    use deltasph_core::comm::Scope;
    let mut s = 5;
    let pos: Vec<Vector<2>> = (0..900)
        .map(|_| Vector([rng(&mut s), rng(&mut s) * 0.5]))
        .collect();
    // a shear with some jitter: neighbours part at different rates
    let vel: Vec<Vector<2>> = pos
        .iter()
        .map(|p| Vector([2.0 * p[1] + 0.1 * (rng(&mut s) - 0.5), 0.0]))
        .collect();
    let (cutoff, skin) = (0.05, 0.01);
    let mut nl = NeighborList::build(&pos, cutoff, skin).unwrap();
    let (mut yes, mut no) = (0, 0);
    for k in 0..40 {
        let tau = k as f64 * 0.001;
        let moved: Vec<Vector<2>> = pos.iter().zip(&vel).map(|(p, v)| *p + *v * tau).collect();
        let plain = nl.covers(&moved);
        let ahead = nl.covers_ahead_in(&pos, Some((&vel, tau)), Scope::alone(pos.len()));
        assert_eq!(plain, ahead, "τ = {tau}");
        if ahead {
            yes += 1;
        } else {
            no += 1;
        }
    }
    assert!(
        yes > 0 && no > 0,
        "the look-ahead both keeps and refuses ({yes}, {no})"
    );
    assert!(nl.covers(&pos));
    assert!(!nl.covers_ahead_in(&pos, Some((&vel, 0.039)), Scope::alone(pos.len())));
}

/// The in-place view of a list's build positions is the copy, for a sorted cloud (identity
/// order: read straight from the build's copy) and an unsorted one (through the inverse).
#[test]
fn the_build_positions_view_is_the_copy() {
    let mut s = 9;
    let pos: Vec<Vector<3>> = (0..3000)
        .map(|_| Vector([rng(&mut s), rng(&mut s), rng(&mut s) * 0.5]))
        .collect();
    let grid = CellGrid::new(&pos, 0.12).unwrap();
    let sorted: Vec<Vector<3>> = grid.order().iter().map(|&o| pos[o as usize]).collect();
    for cloud in [&pos, &sorted] {
        let nl = NeighborList::build(cloud, 0.1, 0.02).unwrap();
        let copy = nl.build_positions();
        let view = nl.build_positions_view();
        let in_order = matches!(view, BuildPositions::Sorted { slot: None, .. });
        assert_eq!(
            in_order,
            std::ptr::eq(cloud, &sorted),
            "read in place when sorted"
        );
        assert_eq!(view.len(), copy.len());
        for (i, x) in copy.iter().enumerate() {
            assert_eq!(view.get(i), *x);
            assert_eq!(*x, cloud[i]);
        }
    }
}
