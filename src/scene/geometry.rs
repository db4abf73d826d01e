//! The region partition of a scene: every lattice site of the whole domain, which region it is
//! in (A, T or M) and which cell of the PD super-lattice holds it.

use serde::Serialize;

use super::{Layout, Scene};
use crate::lattice::Lattice;

/// The three regions of DESIGN.md section 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Region {
    Atomistic,
    Transition,
    Macro,
}

/// One lattice site of the whole domain.
#[derive(Debug, Clone)]
pub struct Site {
    /// Integer lattice coordinates.
    pub n: [i64; 3],
    /// Reference position (Å).
    pub x: [f64; 3],
    pub region: Region,
    /// Index into [`Geometry::cell_centres`].
    pub cell: usize,
}

/// Sites, regions and cells of a scene's whole domain.
#[derive(Debug, Clone)]
pub struct Geometry {
    pub lattice: Lattice,
    /// Sites along each lattice axis (1 on unused axes).
    pub extent: [usize; 3],
    /// Cells along each axis, and atoms per cell along each axis.
    pub cells: [usize; 3],
    pub cell_size: [usize; 3],
    /// Lattice-coordinate boxes [lo, hi) of A and of A ∪ T.
    pub atomistic_box: ([usize; 3], [usize; 3]),
    pub inner_box: ([usize; 3], [usize; 3]),
    pub sites: Vec<Site>,
    /// Reference centre of each cell (mean of its sites), and the region of its sites.
    pub cell_centres: Vec<[f64; 3]>,
    pub cell_regions: Vec<Region>,
}

fn inside(n: [usize; 3], b: &([usize; 3], [usize; 3])) -> bool {
    (0..3).all(|d| n[d] >= b.0[d] && n[d] < b.1[d])
}

impl Geometry {
    /// The partition of a validated scene.
    pub fn new(scene: &Scene) -> Self {
        let lattice = Lattice::new(scene.lattice.kind, scene.lattice.a0);
        let r = &scene.regions;
        let dim = lattice.dim();
        let (mut extent, mut cell_size) = ([1usize; 3], [1usize; 3]);
        let (mut a_lo, mut a_hi, mut t_lo, mut t_hi) = ([0usize; 3], [1usize; 3], [0usize; 3], [1usize; 3]);
        for d in 0..dim {
            let c = r.cell[d];
            let thick = r.transition_cells * c;
            cell_size[d] = c;
            match scene.layout() {
                Layout::OneSided => {
                    extent[d] = r.atomistic[d] + thick + r.macro_points[d] * c;
                    a_hi[d] = r.atomistic[d];
                    t_hi[d] = r.atomistic[d] + thick;
                }
                Layout::Centered => {
                    extent[d] = r.macro_points[d] * c;
                    a_lo[d] = (extent[d] - r.atomistic[d]) / 2;
                    a_hi[d] = a_lo[d] + r.atomistic[d];
                    t_lo[d] = a_lo[d] - thick;
                    t_hi[d] = a_hi[d] + thick;
                }
            }
        }
        let cells = [0, 1, 2].map(|d| extent[d] / cell_size[d]);
        let ncells = cells.iter().product();
        let (mut sums, mut counts) = (vec![[0.0; 3]; ncells], vec![0usize; ncells]);
        let mut cell_regions = vec![Region::Macro; ncells];
        let mut sites = Vec::with_capacity(extent.iter().product());
        for k in 0..extent[2] {
            for j in 0..extent[1] {
                for i in 0..extent[0] {
                    let n = [i, j, k];
                    let region = if inside(n, &(a_lo, a_hi)) {
                        Region::Atomistic
                    } else if inside(n, &(t_lo, t_hi)) {
                        Region::Transition
                    } else {
                        Region::Macro
                    };
                    let c = [0, 1, 2].map(|d| n[d] / cell_size[d]);
                    let cell = c[0] + cells[0] * (c[1] + cells[1] * c[2]);
                    let x = lattice.position(n.map(|v| v as i64));
                    for d in 0..3 {
                        sums[cell][d] += x[d];
                    }
                    counts[cell] += 1;
                    cell_regions[cell] = region;
                    sites.push(Site { n: n.map(|v| v as i64), x, region, cell });
                }
            }
        }
        let cell_centres = sums.iter().zip(&counts).map(|(s, &c)| s.map(|v| v / c as f64)).collect();
        Geometry {
            lattice,
            extent,
            cells,
            cell_size,
            atomistic_box: (a_lo, a_hi),
            inner_box: (t_lo, t_hi),
            sites,
            cell_centres,
            cell_regions,
        }
    }

    /// Reference centre of A (the default centre of a `centered` pulse).
    pub fn atomistic_centre(&self) -> [f64; 3] {
        let (lo, hi) = self.atomistic_box;
        let mid = [0, 1, 2].map(|d| (lo[d] + hi[d] - 1) as i64);
        self.lattice.position(mid).map(|v| v / 2.0)
    }

    /// Number of sites in each region (A, T, M).
    pub fn region_counts(&self) -> [usize; 3] {
        let mut c = [0; 3];
        for s in &self.sites {
            c[s.region as usize] += 1;
        }
        c
    }
}
