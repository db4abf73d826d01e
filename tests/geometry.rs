//! The paper's rectangle (Fig. 11) on the triangular lattice, checked against its definition
//! in Cartesian terms, not against the code's lattice coordinates: rows of atoms at
//! y = j (√3/2) a0, A an exact rectangle of rows, the domain whole cells of 9 atoms centred on
//! their middle atom, and T the ring of cells around A.

use std::collections::{HashMap, HashSet};
use std::path::Path;

use peribridge::scene::{Region, Scene};

/// (row j, atom i of the row) of a position: y = j (√3/2) a0, x = (i + (j mod 2)/2) a0.
fn row_and_index(x: [f64; 3], a0: f64) -> (i64, i64) {
    let j = (x[1] / (a0 * 3f64.sqrt() / 2.0)).round() as i64;
    let i = (x[0] / a0 - 0.5 * j.rem_euclid(2) as f64).round() as i64;
    (j, i)
}

fn check_rectangle(path: &str, atomistic: usize, ring: usize, macro_points: usize) {
    let scene = Scene::load(Path::new(path)).unwrap();
    let g = scene.geometry();
    let a0 = scene.lattice.a0;
    let width = macro_points * 3;
    let a_lo = ((width - atomistic) / 2) as i64;
    let a_hi = a_lo + atomistic as i64;
    let (t_lo, t_hi) = (a_lo - 3 * ring as i64, a_hi + 3 * ring as i64);
    let mut per_row: HashMap<i64, Vec<i64>> = HashMap::new();
    let mut by_cell: HashMap<usize, Vec<usize>> = HashMap::new();
    for (k, s) in g.sites.iter().enumerate() {
        let (j, i) = row_and_index(s.x, a0);
        // Every site is on the lattice's rows, at its row's offset.
        assert!(
            (s.x[1] - j as f64 * a0 * 3f64.sqrt() / 2.0).abs() < 1e-9
                && (s.x[0] / a0 - i as f64 - 0.5 * j.rem_euclid(2) as f64).abs() < 1e-9
        );
        per_row.entry(j).or_default().push(i);
        by_cell.entry(s.cell).or_default().push(k);
        let in_a = (a_lo..a_hi).contains(&j) && (a_lo..a_hi).contains(&i);
        assert_eq!(s.region == Region::Atomistic, in_a, "{path}: site at row {j}, index {i} is {:?}", s.region);
        let in_at = (t_lo..t_hi).contains(&j) && (t_lo..t_hi).contains(&i);
        if in_at && !in_a {
            assert_eq!(s.region, Region::Transition, "{path}: row {j}, index {i} inside A ∪ T's rectangle");
        }
    }
    // The domain: `width` rows of `width` atoms, each row contiguous; its ends step by up to two
    // atoms (the rhombi of successive cell rows are 1.5 a0 apart).
    assert_eq!(per_row.len(), width);
    for (j, is) in &per_row {
        let set: HashSet<i64> = is.iter().copied().collect();
        let (lo, hi) = (*set.iter().min().unwrap(), *set.iter().max().unwrap());
        assert_eq!(set.len(), width, "row {j}");
        assert_eq!((hi - lo + 1) as usize, width, "row {j} has a gap");
        assert!((0..=2).contains(&lo), "row {j} starts at {lo}");
    }
    // Cells: 9 atoms each, centred on their middle atom, one region's cells each, M cells wholly
    // outside A ∪ T's rectangle and T's atoms within one cell (3 a0) of it.
    assert_eq!(by_cell.len(), macro_points * macro_points);
    for (c, members) in &by_cell {
        assert_eq!(members.len(), 9, "cell {c}");
        let centre = g.cell_centres[*c];
        assert!(members.iter().any(|&k| (0..2).all(|d| (g.sites[k].x[d] - centre[d]).abs() < 1e-9)), "cell {c}: centre is no atom");
        let regions: HashSet<_> = members.iter().map(|&k| g.sites[k].region as u8).collect();
        if g.cell_regions[*c] == Region::Macro {
            assert_eq!(regions.len(), 1);
        }
        for &k in members {
            let (j, i) = row_and_index(g.sites[k].x, a0);
            if g.sites[k].region == Region::Transition {
                assert!(j >= t_lo && j < t_hi && i >= t_lo - 3 && i < t_hi + 3, "T atom row {j} index {i} beyond the ring");
            }
        }
    }
    // The pulse's default centre is A's centroid, the domain's centre.
    let centre = g.atomistic_centre();
    let mid_row = (a_lo + a_hi - 1) as f64 / 2.0;
    assert!((centre[1] - mid_row * a0 * 3f64.sqrt() / 2.0).abs() < 1e-9);
    assert!((centre[0] - ((a_lo + a_hi - 1) as f64 / 2.0 + 0.25) * a0).abs() < 1e-9, "{centre:?}");
    eprintln!("{path}: regions {:?}", g.region_counts());
}

#[test]
fn wave2d_is_the_papers_rectangle() {
    check_rectangle("configs/wave2d.toml", 150, 5, 160);
}

#[test]
fn wave2d_small_is_the_same_rectangle_scaled_down() {
    check_rectangle("configs/wave2d-small.toml", 30, 2, 24);
}
