//! Element deflections and forces, (4.5) with backlash; the element stiffnesses from the modes;
//! the plain elements' forces assembled once into a CSR matrix (and, for small models on CPUs
//! with AVX2 and FMA, a dense copy of it, [`DenseForce`]).

use super::simd::{self, Fma};
use super::Dynamics;
use crate::system::{StiffnessLaw, System};

/// A plain element (force `k d + c d'`, `d = a^T q`) and, for each pair (a, b) of its row
/// entries (row-major, `len x len`), the slot of `K[a][b]` in the assembled matrix (`None` if
/// row a is a prescribed DOF).
#[derive(Debug, Clone)]
pub(super) struct AssembledElement {
    pub(super) element: usize,
    coef: Vec<f64>,
    slot: Vec<Option<usize>>,
}

impl AssembledElement {
    /// Add `value * a a^T` (the element's stiffness or damping pattern) into `target`.
    pub(super) fn scatter(&self, value: f64, target: &mut [f64]) {
        let n = self.coef.len();
        for (ab, slot) in self.slot.iter().enumerate() {
            if let Some(s) = *slot {
                target[s] += value * self.coef[ab / n] * self.coef[ab % n];
            }
        }
    }
}

/// `K` and `C` of the plain elements, rows = free DOFs, columns = all DOFs, in CSR: the
/// plain elements' generalised forces are `-(K q + C u)`. A planetary stage couples each planet
/// with its sun and carrier only, so the pattern stays sparse (nnz ~ 4 per DOF) for long chains.
#[derive(Debug, Clone, Default)]
pub(super) struct ForceMatrix {
    pub(super) start: Vec<usize>,
    pub(super) col: Vec<usize>,
    pub(super) k: Vec<f64>,
    pub(super) c: Vec<f64>,
}

impl ForceMatrix {
    /// The pattern of the given elements' rows, and the elements with their slots in it (values
    /// zero).
    pub(super) fn pattern(sys: &System, elements: &[usize]) -> (ForceMatrix, Vec<AssembledElement>) {
        let nf = sys.n_free;
        let mut cols: Vec<Vec<usize>> = vec![vec![]; nf];
        for &e in elements {
            for &(i, _) in &sys.elements[e].row {
                for &(j, _) in &sys.elements[e].row {
                    if i < nf && !cols[i].contains(&j) {
                        cols[i].push(j);
                    }
                }
            }
        }
        let mut m = ForceMatrix::default();
        m.start.push(0);
        for c in &mut cols {
            c.sort_unstable();
            m.col.extend_from_slice(c);
            m.start.push(m.col.len());
        }
        m.k = vec![0.0; m.col.len()];
        m.c = vec![0.0; m.col.len()];
        let slot_of = |i: usize, j: usize| -> Option<usize> {
            (i < nf).then(|| {
                let (a, b) = (m.start[i], m.start[i + 1]);
                a + m.col[a..b].binary_search(&j).expect("pattern holds every pair")
            })
        };
        let assembled = elements
            .iter()
            .map(|&e| {
                let row = &sys.elements[e].row;
                AssembledElement {
                    element: e,
                    coef: row.iter().map(|r| r.1).collect(),
                    slot: row
                        .iter()
                        .flat_map(|&(i, _)| row.iter().map(move |&(j, _)| (i, j)))
                        .map(|(i, j)| slot_of(i, j))
                        .collect(),
                }
            })
            .collect();
        (m, assembled)
    }
}

/// Which terms sum into each stiffness entry of a [`ForceMatrix`], so that the entries an
/// element touches are recomputed alone when its stiffness changes, with the same sum in the
/// same order as the whole assembly (bit-identical to it).
#[derive(Debug, Clone, Default)]
pub(super) struct SlotTerms {
    /// slot `s` sums `kel[e] * a * b` over `(e, a, b)` in `terms[start[s]..start[s + 1]]`
    start: Vec<usize>,
    terms: Vec<(usize, f64, f64)>,
    /// the row (free DOF) of each slot
    row: Vec<usize>,
    /// the slots of each element (empty for one not assembled)
    slots_of: Vec<Vec<usize>>,
    /// the slots to recompute, and a mark per slot
    todo: Vec<usize>,
    marked: Vec<bool>,
}

impl SlotTerms {
    pub(super) fn new(mat: &ForceMatrix, assembled: &[AssembledElement], n_elements: usize) -> Self {
        let nnz = mat.col.len();
        let mut per: Vec<Vec<(usize, f64, f64)>> = vec![vec![]; nnz];
        let mut slots_of = vec![vec![]; n_elements];
        for ae in assembled {
            let n = ae.coef.len();
            for (ab, slot) in ae.slot.iter().enumerate() {
                if let Some(s) = *slot {
                    per[s].push((ae.element, ae.coef[ab / n], ae.coef[ab % n]));
                    if !slots_of[ae.element].contains(&s) {
                        slots_of[ae.element].push(s);
                    }
                }
            }
        }
        let mut row = vec![0; nnz];
        for i in 0..mat.start.len().saturating_sub(1) {
            row[mat.start[i]..mat.start[i + 1]].iter_mut().for_each(|r| *r = i);
        }
        let mut start = vec![0];
        let mut terms = vec![];
        for p in per {
            terms.extend(p);
            start.push(terms.len());
        }
        SlotTerms { start, terms, row, slots_of, todo: vec![], marked: vec![false; nnz] }
    }
}

/// The assembled forces as one dense, column-major matrix `-[K C]` (rows padded to a multiple of
/// 4) applied to `[q; u]` with AVX2 and FMA: for the small models this is meant for (up to 32
/// free DOFs; the testbed has 13) the dense product in 4-wide fused multiply-adds costs fewer
/// instructions than the CSR pass, whose cost is in its index loads.
#[derive(Debug, Clone)]
pub(super) struct DenseForce {
    /// padded row count
    rows: usize,
    nf: usize,
    m: Vec<f64>,
    fma: Fma,
}

impl DenseForce {
    /// `None` above 32 free DOFs or without AVX2 and FMA.
    pub(super) fn new(mat: &ForceMatrix, nf: usize) -> Option<Self> {
        let fma = Fma::detect()?;
        let rows = nf.div_ceil(4) * 4;
        if nf == 0 || rows > simd::MAX_ROWS {
            return None;
        }
        let mut d = DenseForce { rows, nf, m: vec![0.0; rows * 2 * nf], fma };
        for i in 0..nf {
            for s in mat.start[i]..mat.start[i + 1] {
                d.m[(nf + mat.col[s]) * rows + i] = -mat.c[s];
            }
        }
        d.load(mat);
        Some(d)
    }

    /// Copy one stiffness entry (slot `s`, row `i`) from the CSR matrix.
    fn load_one(&mut self, mat: &ForceMatrix, s: usize, i: usize) {
        self.m[mat.col[s] * self.rows + i] = -mat.k[s];
    }

    /// Copy the stiffness columns from the CSR matrix.
    fn load(&mut self, mat: &ForceMatrix) {
        let (rows, nf) = (self.rows, self.nf);
        self.m[..rows * nf].iter_mut().for_each(|x| *x = 0.0);
        for i in 0..nf {
            for s in mat.start[i]..mat.start[i + 1] {
                self.m[mat.col[s] * rows + i] = -mat.k[s];
            }
        }
    }

    /// `force = -(K q + C u)` with `qu = [q; u]`.
    pub(super) fn apply(&self, qu: &[f64], force: &mut [f64]) {
        assert!(qu.len() == 2 * self.nf && force.len() == self.nf);
        simd::dense_product(self.fma, self.rows, &self.m, qu, force);
    }
}

impl Dynamics<'_> {
    /// Current stiffness of every element.
    #[must_use]
    pub fn stiffness(&self) -> &[f64] {
        &self.kel
    }

    /// Override the element stiffnesses (linearisation at mean stiffness, say); the modes are
    /// left as they are until the next [`Self::set_modes`].
    pub fn set_stiffness(&mut self, kel: &[f64]) {
        self.kel.copy_from_slice(kel);
        self.assemble_stiffness();
    }

    fn assemble_stiffness(&mut self) {
        self.mat.k.iter_mut().for_each(|x| *x = 0.0);
        for ae in &self.assembled {
            ae.scatter(self.kel[ae.element], &mut self.mat.k);
        }
        if let Some(dense) = &mut self.dense {
            dense.load(&self.mat);
        }
        self.k_assembled = true;
    }

    /// Recompute the stiffness entries of the elements in `changed` alone: each entry is the
    /// same sum, in the same order, as [`Self::assemble_stiffness`] forms it.
    fn reassemble(&mut self, changed: &[usize]) {
        let st = &mut self.slot_terms;
        for &e in changed {
            for &s in &st.slots_of[e] {
                if !st.marked[s] {
                    st.marked[s] = true;
                    st.todo.push(s);
                }
            }
        }
        for &s in &st.todo {
            st.marked[s] = false;
            let mut v = 0.0;
            for &(e, a, b) in &st.terms[st.start[s]..st.start[s + 1]] {
                v += self.kel[e] * a * b;
            }
            self.mat.k[s] = v;
            if let Some(dense) = &mut self.dense {
                dense.load_one(&self.mat, s, st.row[s]);
            }
        }
        st.todo.clear();
    }

    /// The stiffness of element `i` from the modes.
    #[inline]
    fn element_k(&self, i: usize) -> f64 {
        let e = &self.sys.elements[i];
        match &e.law {
            StiffnessLaw::Constant(k) => *k,
            StiffnessLaw::Switched { switch, levels, faults } => {
                let seg = self.modes.seg[*switch] as usize;
                let base = levels[seg.min(levels.len() - 1)];
                let mut k = base;
                for f in faults {
                    if self.modes.seg[f.switch] == 0 {
                        // the drop depends on the contact zone: double contact at above-mean levels
                        k -= if base > e.mean_k { f.drop_double } else { f.drop_single };
                    }
                }
                k.max(0.0)
            }
            // segment means until a state is at hand (`set_modes`, the right-hand side)
            StiffnessLaw::Smooth { switch, table, faults } => {
                let seg = (self.modes.seg[*switch] as usize).min(table.splines.len() - 1);
                let mut k = table.segment_means()[seg];
                for f in faults {
                    if f.open(self.modes.seg[f.switch]) {
                        k -= match &f.profile {
                            Some(p) => p.segment_means()[(self.modes.seg[f.switch] as usize).min(p.splines.len() - 1)],
                            None => f.drop_single,
                        };
                    }
                }
                k.max(0.0)
            }
        }
    }

    /// Recompute element stiffnesses from the modes.
    pub fn refresh_stiffness(&mut self) {
        let mut changed = std::mem::take(&mut self.changed);
        changed.clear();
        for i in 0..self.sys.elements.len() {
            self.refresh_element(i, &mut changed);
        }
        self.finish_refresh(changed);
    }

    /// [`Self::refresh_stiffness`] after a change of the segments of `switches` alone: only the
    /// elements whose law reads one of them (the same values).
    pub(super) fn refresh_after_switches(&mut self, switches: &[usize]) {
        let mut changed = std::mem::take(&mut self.changed);
        changed.clear();
        for &s in switches {
            for k in 0..self.switch_elements[s].len() {
                let i = self.switch_elements[s][k];
                self.refresh_element(i, &mut changed);
            }
        }
        self.finish_refresh(changed);
    }

    #[inline]
    fn refresh_element(&mut self, i: usize, changed: &mut Vec<usize>) {
        let k = self.element_k(i);
        if k.to_bits() != self.kel[i].to_bits() {
            changed.push(i);
        }
        self.kel[i] = k;
    }

    fn finish_refresh(&mut self, changed: Vec<usize>) {
        if self.k_assembled {
            self.reassemble(&changed);
        } else {
            self.assemble_stiffness();
        }
        self.changed = changed;
    }

    /// Stiffness of a smooth-law element at the state (t, y) with the modes held: its table in
    /// the mesh switch's segment at the switch angle, less the open fault windows' drops (a
    /// profile at its window's angle; a constant drop, single or double by the level against
    /// the mean).
    #[inline]
    pub fn smooth_stiffness(&self, e: usize, t: f64, phi: f64, w: f64, y: &[f64]) -> Option<f64> {
        let el = &self.sys.elements[e];
        let StiffnessLaw::Smooth { switch, table, faults } = &el.law else { return None };
        let x = super::events::reduce(self.switch_angle_at(*switch, t, phi, w, y).0);
        let base = table.eval(self.modes.seg[*switch] as usize, x);
        let mut k = base;
        for f in faults {
            let seg = self.modes.seg[f.switch];
            if f.open(seg) {
                k -= match &f.profile {
                    Some(p) => {
                        p.eval(seg as usize, super::events::reduce(self.switch_angle_at(f.switch, t, phi, w, y).0))
                    }
                    None => {
                        if base > el.mean_k {
                            f.drop_double
                        } else {
                            f.drop_single
                        }
                    }
                };
            }
        }
        Some(k.max(0.0))
    }

    /// Refresh the stiffness of the smooth-law elements at the state (t, y).
    pub fn refresh_smooth(&mut self, t: f64, y: &[f64]) {
        if self.smooth.is_empty() {
            return;
        }
        let (phi, w, _) = self.sys.profile.state(t);
        for i in 0..self.smooth.len() {
            let e = self.smooth[i];
            if let Some(k) = self.smooth_stiffness(e, t, phi, w, y) {
                self.kel[e] = k;
            }
        }
    }

    /// Deflection and its rate of element `e` (transmission error subtracted).
    #[inline]
    pub fn deflection(&self, e: usize, phi: f64, w: f64) -> (f64, f64) {
        self.deflection_in(e, &self.q, &self.u, phi, w)
    }

    /// [`Self::deflection`] from the coordinates `q`, `u` (of every DOF the element reads).
    #[inline]
    pub(super) fn deflection_in(&self, e: usize, q: &[f64], u: &[f64], phi: f64, w: f64) -> (f64, f64) {
        let el = &self.sys.elements[e];
        let mut d = 0.0;
        let mut v = 0.0;
        for &(j, c) in &el.row {
            d += c * q[j];
            v += c * u[j];
        }
        for te in &el.te {
            let (s, c) = (te.rate * phi + te.phase).sin_cos();
            d -= te.amplitude * s;
            v -= te.amplitude * te.rate * w * c;
        }
        (d, v)
    }

    /// Elastic + dissipative force of an element along its deflection, (4.5) with backlash.
    #[inline]
    pub fn element_force(&self, e: usize, d: f64, v: f64) -> f64 {
        self.element_force_with(e, self.kel[e], d, v)
    }

    /// [`Self::element_force`] with the stiffness `k` given (a smooth law at the state).
    #[inline]
    pub fn element_force_with(&self, e: usize, k: f64, d: f64, v: f64) -> f64 {
        let el = &self.sys.elements[e];
        if el.half_backlash > 0.0 {
            match self.modes.contact[e] {
                1 => k * (d - el.half_backlash) + el.damping * v,
                -1 => k * (d + el.half_backlash) + el.damping * v,
                _ => {
                    if el.damping_in_gap {
                        el.damping * v
                    } else {
                        0.0
                    }
                }
            }
        } else {
            k * d + el.damping * v
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::dynamics::Dynamics;
    use crate::spec::ModelSpec;
    use crate::system::System;

    /// The shipped testbed with the cracked annulus.
    fn testbed() -> System {
        let doc: serde_json::Value =
            toml::from_str(include_str!("../../../../python/empt/data/testbed.toml")).expect("testbed.toml parses");
        let mut components = doc["components"].clone();
        for c in components.as_array_mut().expect("components") {
            if c["name"] == "stage2" {
                c["faults"] = serde_json::json!([{"gear": "annulus", "tooth": 0, "stiffness_drop": 2e7}]);
            }
        }
        let spec = ModelSpec::from_json(&serde_json::json!({"components": components}).to_string()).expect("spec");
        System::build(&spec).expect("model builds")
    }

    #[test]
    fn refreshing_the_changed_elements_alone_equals_the_whole_assembly_to_the_bit() {
        let sys = testbed();
        let mut dy = Dynamics::new(&sys);
        let ns = sys.switches.len();
        assert!(ns > 4 && dy.dense.is_some());
        // a walk through mode combinations, one to three switches changing at a time
        let mut state = 1u64;
        for step in 0..200 {
            for _ in 0..1 + step % 3 {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let s = (state >> 33) as usize % ns;
                dy.modes.seg[s] = ((state >> 20) % 3) as u16;
            }
            dy.refresh_stiffness();
            let (k, m) = (dy.mat.k.clone(), dy.dense.as_ref().map(|d| d.m.clone()));
            dy.assemble_stiffness();
            assert!(k.iter().zip(&dy.mat.k).all(|(a, b)| a.to_bits() == b.to_bits()), "step {step}");
            assert_eq!(
                m.map(|m| m.iter().map(|x| x.to_bits()).collect::<Vec<_>>()),
                dy.dense.as_ref().map(|d| d.m.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
            );
        }
    }
}
