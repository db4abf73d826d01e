//! The region partition of a scene: every lattice site of the whole domain, which region it is
//! in (A, T or M) and which cell of the PD super-lattice holds it.

use serde::Serialize;

use super::{Layout, Scene};
use crate::lattice::Lattice;

/// The three regions of docs/design.md section 1.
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
    /// Reference centre of A.
    centre: [f64; 3],
    /// A `[load]`'s H and C: the blow-up guard's bound on a site grows by the site's reach at
    /// full load, |H (X − C)|.
    load: Option<([[f64; 3]; 3], [f64; 3])>,
}

/// A box [lo, hi) of lattice (or row-offset) coordinates.
type Box3 = ([usize; 3], [usize; 3]);

fn inside(n: [usize; 3], b: &Box3) -> bool {
    (0..3).all(|d| n[d] >= b.0[d] && n[d] < b.1[d])
}

impl Geometry {
    /// The partition of a validated scene.
    pub fn new(scene: &Scene) -> Self {
        let mut g = match scene.layout() {
            Layout::Rectangle => Self::rectangle(scene),
            Layout::Strip => Self::strip(scene),
            _ => Self::block(scene),
        };
        if let Some(load) = &scene.load {
            g.load = Some((load.h(), g.domain_centre()));
        }
        g
    }

    /// The blow-up guard's bound on any atom's or point's displacement (Å): the largest
    /// [`displacement_bound_at`](Self::displacement_bound_at) over the sites.
    pub fn displacement_bound(&self) -> f64 {
        self.sites.iter().map(|s| self.displacement_bound_at(s.x)).fold(super::MAX_DISPLACEMENT * self.lattice.a0, f64::max)
    }

    /// The guard's bound for the site at reference `x` (Å): [`super::MAX_DISPLACEMENT`]
    /// spacings, and the load's reach at that site, |H (x − C)|, on top.
    pub fn displacement_bound_at(&self, x: [f64; 3]) -> f64 {
        let base = super::MAX_DISPLACEMENT * self.lattice.a0;
        match &self.load {
            None => base,
            Some((h, c)) => {
                base + crate::tensor::mat_vec(h, std::array::from_fn(|d| x[d] - c[d])).iter().map(|v| v * v).sum::<f64>().sqrt()
            }
        }
    }

    /// The one-sided or centred block of a chain or a cubic lattice.
    fn block(scene: &Scene) -> Self {
        let lattice = Lattice::new(scene.lattice.kind, scene.lattice.a0);
        let r = &scene.regions;
        let dim = lattice.dim();
        let (mut extent, mut cell_size) = ([1usize; 3], [1usize; 3]);
        let (mut a_lo, mut a_hi, mut t_lo, mut t_hi) = ([0usize; 3], [1usize; 3], [0usize; 3], [1usize; 3]);
        for d in 0..dim {
            let c = r.cell[d];
            let thick = r.transition_cells * c;
            cell_size[d] = c;
            if scene.layout() == Layout::OneSided {
                extent[d] = r.atomistic[d] + thick + r.macro_points[d] * c;
                a_hi[d] = r.atomistic[d];
                t_hi[d] = r.atomistic[d] + thick;
            } else {
                extent[d] = r.macro_points[d] * c;
                a_lo[d] = (extent[d] - r.atomistic[d]) / 2;
                a_hi[d] = a_lo[d] + r.atomistic[d];
                t_lo[d] = a_lo[d] - thick;
                t_hi[d] = a_hi[d] + thick;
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
        let mid = [0, 1, 2].map(|d| (a_lo[d] + a_hi[d] - 1) as i64);
        let centre = lattice.position(mid).map(|v| v / 2.0);
        Geometry {
            centre,
            load: None,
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

    /// The paper's rectangle (Fig. 11) on the triangular lattice. Atom rows j are y = j (√3/2) a0,
    /// and row-offset coordinates (i, j) put atom i of row j at x = (i + (j mod 2)/2) a0: the
    /// lattice site n = (i − ⌊j/2⌋, j). The cells are the super-lattice's c × c rhombi of
    /// lattice coordinates ([`Self::bands`]); each row of cells takes the `macro_points[0]`
    /// cells whose centres fall in the domain's width, so the domain is whole cells, and its left
    /// and right edges step by up to two atoms (successive rows of rhombi are 1.5 a0 apart). A is the exact rectangle of `atomistic` atoms × rows at
    /// the centre, A ∪ T the rectangle `transition_cells` cells wider on every side; a cell
    /// with an atom in A ∪ T's rectangle is T's (bar its atoms in A): the jag where the
    /// rhombi cross a vertical edge belongs to T. `extent` and the boxes are in (i, j).
    fn rectangle(scene: &Scene) -> Self {
        let r = &scene.regions;
        let c = [r.cell[0], r.cell[1]];
        let extent = [r.macro_points[0] * c[0], r.macro_points[1] * c[1], 1];
        let box_of = |width: [usize; 2]| -> ([usize; 3], [usize; 3]) {
            let lo = [(extent[0] - width[0]) / 2, (extent[1] - width[1]) / 2, 0];
            (lo, [lo[0] + width[0], lo[1] + width[1], 1])
        };
        let atomistic_box = box_of([r.atomistic[0], r.atomistic[1]]);
        let inner_box = box_of([0, 1].map(|d| r.atomistic[d] + 2 * r.transition_cells * c[d]));
        let usize_offset = |o: [i64; 2]| [o[0] as usize, o[1] as usize, 0];
        Self::bands(
            scene,
            [r.macro_points[0], r.macro_points[1]],
            (extent, atomistic_box, inner_box),
            |o| inside(usize_offset(o), &atomistic_box),
            |o| inside(usize_offset(o), &inner_box),
        )
    }

    /// The strip (for R(k, θ)): A from the free end of the normal axis, then T, then M,
    /// periodic across ([`Scene::period`]). Interface across the rows (normal x): bands of
    /// cells are `atomistic[1]` rows, A is every atom i < `atomistic[0]` of its row and A ∪ T
    /// every cell with an atom at i < `atomistic[0]` + T's thickness, so that, as in the
    /// rectangle, the jag of the rhombi at A's vertical edge belongs to T; the free end steps by
    /// up to two atoms. Interface along a row (normal y): A is rows j < `atomistic[0]`, A ∪ T
    /// `transition_cells` bands more, and each band holds the `atomistic[1]`/c cells of the
    /// period (rhombi that cross the box's edge have their sites wrapped into it, the cell
    /// centre taken before the wrap).
    fn strip(scene: &Scene) -> Self {
        let r = &scene.regions;
        let c = r.cell[0];
        let (a, across, thick) = (r.atomistic[0], r.atomistic[1], r.transition_cells * c);
        let along = a / c + r.transition_cells + r.macro_points[0];
        let normal = scene.normal_axis();
        let (cells, extent) =
            if normal == 0 { ([along, across / c], [along * c, across, 1]) } else { ([across / c, along], [across, along * c, 1]) };
        let boxes = |n: usize| {
            let mut hi = [extent[0], extent[1], 1];
            hi[normal] = n;
            ([0, 0, 0], hi)
        };
        let (atomistic_box, inner_box) = (boxes(a), boxes(a + thick));
        let mut g =
            Self::bands(scene, cells, (extent, atomistic_box, inner_box), |o| o[normal] < a as i64, |o| o[normal] < (a + thick) as i64);
        let period = scene.period().expect("a strip is periodic");
        g.sites.iter_mut().for_each(|s| s.x = period.wrap(s.x));
        g.cell_centres.iter_mut().for_each(|x| *x = period.wrap(*x));
        g
    }

    /// Sites and cells of `cells[1]` bands of `cells[0]` c × c rhombi of lattice coordinates:
    /// cell (p, q) holds n ∈ [c p', c p' + c) × [c q, c q + c), p' = p − ⌊q/2⌋, centred on its
    /// middle atom. A site is A's if `in_a` of its row-offset coordinates (i, j); a cell with a
    /// site `in_inner` is T's (bar its sites in A), any other M's. Sites in row order.
    fn bands(
        scene: &Scene,
        cells: [usize; 2],
        (extent, atomistic_box, inner_box): ([usize; 3], Box3, Box3),
        in_a: impl Fn([i64; 2]) -> bool,
        in_inner: impl Fn([i64; 2]) -> bool,
    ) -> Self {
        let lattice = Lattice::new(scene.lattice.kind, scene.lattice.a0);
        let c = [scene.regions.cell[0], scene.regions.cell[1]];
        let row_offset = |n: [i64; 2]| [n[0] + n[1].div_euclid(2), n[1]];
        let (mut sites, mut cell_centres, mut cell_regions) = (Vec::new(), Vec::new(), Vec::new());
        for q in 0..cells[1] as i64 {
            for p in 0..cells[0] as i64 {
                let p = p - q.div_euclid(2);
                let members: Vec<[i64; 2]> =
                    (0..c[1] as i64).flat_map(|b| (0..c[0] as i64).map(move |a| [c[0] as i64 * p + a, c[1] as i64 * q + b])).collect();
                let inner = members.iter().any(|&n| in_inner(row_offset(n)));
                let cell = cell_centres.len();
                let mut centre = [0.0; 3];
                let mut kinds = Vec::new();
                for &n in &members {
                    let region = match (in_a(row_offset(n)), inner) {
                        (true, _) => Region::Atomistic,
                        (false, true) => Region::Transition,
                        (false, false) => Region::Macro,
                    };
                    let x = lattice.position([n[0], n[1], 0]);
                    (0..3).for_each(|d| centre[d] += x[d] / members.len() as f64);
                    kinds.push(region);
                    sites.push(Site { n: [n[0], n[1], 0], x, region, cell });
                }
                cell_centres.push(centre);
                cell_regions.push(if kinds.contains(&Region::Transition) { Region::Transition } else { kinds[0] });
            }
        }
        let a: Vec<&Site> = sites.iter().filter(|s| s.region == Region::Atomistic).collect();
        let centre = [0, 1, 2].map(|d| a.iter().map(|s| s.x[d]).sum::<f64>() / a.len().max(1) as f64);
        // Sites in row order (j, then i), the order of LAMMPS's ids.
        sites.sort_by_key(|s| {
            let o = row_offset([s.n[0], s.n[1]]);
            (o[1], o[0])
        });
        let cells = [cells[0], cells[1], 1];
        Geometry {
            centre,
            load: None,
            lattice,
            extent,
            cells,
            cell_size: [c[0], c[1], 1],
            atomistic_box,
            inner_box,
            sites,
            cell_centres,
            cell_regions,
        }
    }

    /// Reference centre of A (the default centre of a `centered` or `rectangle` pulse).
    /// The domain's outer boundary, where a load acts (`[load]`): the cells whose centres lie
    /// within ¾ of a cell spacing `h` of the extreme cell centres along an axis of the
    /// lattice's dimension that is not periodic (the strip's `period`).
    pub fn outer_cells(&self, period: Option<super::Period>, h: f64) -> Vec<bool> {
        let dim = self.lattice.dim();
        let (lo, hi) = crate::tensor::bounding_box(&self.cell_centres);
        let free = |d: usize| d < dim && period.is_none_or(|p| p.axis != d);
        self.cell_centres.iter().map(|c| (0..3).filter(|&d| free(d)).any(|d| c[d] - lo[d] < 0.75 * h || hi[d] - c[d] < 0.75 * h)).collect()
    }

    /// The domain's centre C, the mean of its sites (the load's origin).
    pub fn domain_centre(&self) -> [f64; 3] {
        let n = self.sites.len().max(1) as f64;
        let sum = self.sites.iter().fold([0.0; 3], |s, site| std::array::from_fn(|d| s[d] + site.x[d]));
        sum.map(|v| v / n)
    }

    pub fn atomistic_centre(&self) -> [f64; 3] {
        self.centre
    }

    /// The geometry without the sites `removed` (indices in order): A's defects. Cells, boxes
    /// and A's centre stay the perfect lattice's.
    pub fn remove_sites(&mut self, removed: &[usize]) {
        let mut next = removed.iter().peekable();
        let mut i = 0;
        self.sites.retain(|_| {
            let gone = next.next_if_eq(&&i).is_some();
            i += 1;
            !gone
        });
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
