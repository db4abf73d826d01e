//! The coupled step on N ranks (docs/mpi.md, "The coupled step"). LAMMPS decomposes A ∪ T
//! over the ranks and calls the `fix external` back on each with its local atoms, which move
//! between ranks when LAMMPS re-neighbours. Rank 0 owns every cell of T and all of M (on its
//! threads): at every step each other rank sends it, point to point, the zone's atoms it holds
//! now that the step reads — LAMMPS id, x, v, f: 10 doubles each — and rank 0 runs the zone's
//! step on them as if they were its own local atoms and sends each rank x, v, f back for the
//! atoms it sent (9 doubles each). The ids travel with the atoms, so migration needs no
//! bookkeeping. No gather over all atoms, no collective: 2(N − 1) messages per step.
//!
//! Which atoms a step reads is fixed by the step number alone ([`TransitionZone::reads`]): the
//! cells the join touches and those the zone integrates at every step, and every atom of the
//! zone at the absorber's steps and at the first call of each `run`. A rank that sent too few
//! would make rank 0's zone refuse the step ("not among the atoms LAMMPS handed to the zone"), not run it wrong.
//!
//! A failure on rank 0 (the zone's error, a blow-up of M, a panic) is sent with the replies, so
//! every rank's callback fails at the same step and LAMMPS's timeout, which the ranks check
//! together, stops them all there.

use std::panic::{catch_unwind, AssertUnwindSafe};

use super::zone::TransitionZone;
use crate::lammps::{CallbackResult, ExternalStep, Tag, World};
use crate::tensor::V3;

/// Message tags: a rank's atoms to rank 0, and rank 0's reply.
const ATOMS: i32 = 7101;
const REPLY: i32 = 7102;
/// Doubles per atom sent (id, x, v, f) and returned (x, v, f).
const SENT: usize = 10;
const RETURNED: usize = 9;

/// Which zone atoms a rank reads at a call.
struct Picker {
    /// By LAMMPS id: 1 for atoms every call reads, 2 for the rest of the zone, 0 for A's.
    kind: Vec<u8>,
    absorb_every: Option<i64>,
    last_step: Option<i64>,
}

impl Picker {
    fn new(zone: &TransitionZone) -> Self {
        let (every, rest, absorb_every) = zone.reads();
        let max = every.iter().chain(&rest).copied().max().unwrap_or(0).max(0) as usize;
        let mut kind = vec![0u8; max + 1];
        every.iter().for_each(|&t| kind[t as usize] = 1);
        rest.iter().for_each(|&t| kind[t as usize] = 2);
        Picker { kind, absorb_every, last_step: None }
    }

    /// This call's local indices: those every call reads first (in local order), then the
    /// others when the call reads all — so the first part keeps its order between calls and
    /// rank 0's zone its index map.
    fn pick(&mut self, s: &ExternalStep<'_>) -> (Vec<usize>, usize) {
        let n = s.timestep;
        let all = self.last_step.is_none_or(|last| last == n) || self.absorb_every.is_some_and(|k| n % k == 0);
        self.last_step = Some(n);
        let kind = |i: usize| self.kind.get(s.ids[i] as usize).copied().unwrap_or(0);
        let mut picked: Vec<usize> = (0..s.ids.len()).filter(|&i| kind(i) == 1).collect();
        let every = picked.len();
        if all {
            picked.extend((0..s.ids.len()).filter(|&i| kind(i) == 2));
        }
        (picked, every)
    }
}

fn pack(s: &ExternalStep<'_>, picked: &[usize], every: usize) -> Vec<f64> {
    let mut m = Vec::with_capacity(2 + SENT * picked.len());
    m.extend([every as f64, (picked.len() - every) as f64]);
    for &i in picked {
        m.push(s.ids[i] as f64);
        m.extend(s.x[i].iter().chain(&s.v[i]).chain(&s.f[i]));
    }
    m
}

fn unpack_reply(s: &mut ExternalStep<'_>, picked: &[usize], reply: &[f64]) {
    for (&i, r) in picked.iter().zip(reply.chunks_exact(RETURNED)) {
        s.x[i].copy_from_slice(&r[0..3]);
        s.v[i].copy_from_slice(&r[3..6]);
        s.f[i].copy_from_slice(&r[6..9]);
    }
}

/// The atoms of every rank as one step: each rank's every-call part first, then the rests.
struct Gathered {
    ids: Vec<Tag>,
    x: Vec<V3>,
    v: Vec<V3>,
    f: Vec<V3>,
    /// For each rank, where its atoms are in the arrays (its every-call part, then its rest).
    places: Vec<Vec<usize>>,
}

impl Gathered {
    fn of(messages: &[Vec<f64>]) -> Self {
        let head = |m: &Vec<f64>| (m[0] as usize, m[1] as usize);
        let total: usize = messages.iter().map(|m| head(m).0 + head(m).1).sum();
        let mut g = Gathered { ids: Vec::with_capacity(total), x: vec![], v: vec![], f: vec![], places: vec![vec![]; messages.len()] };
        let add = |g: &mut Gathered, r: usize, rows: &[f64]| {
            for a in rows.chunks_exact(SENT) {
                g.places[r].push(g.ids.len());
                g.ids.push(a[0] as Tag);
                g.x.push([a[1], a[2], a[3]]);
                g.v.push([a[4], a[5], a[6]]);
                g.f.push([a[7], a[8], a[9]]);
            }
        };
        for (r, m) in messages.iter().enumerate() {
            add(&mut g, r, &m[2..2 + SENT * head(m).0]);
        }
        for (r, m) in messages.iter().enumerate() {
            add(&mut g, r, &m[2 + SENT * head(m).0..]);
        }
        g
    }

    fn reply(&self, r: usize, status: f64) -> Vec<f64> {
        let mut m = Vec::with_capacity(1 + RETURNED * self.places[r].len());
        m.push(status);
        for &j in &self.places[r] {
            m.extend(self.x[j].iter().chain(&self.v[j]).chain(&self.f[j]));
        }
        m
    }
}

/// What the exchange between ranks moved, for the run's summary: per step on average, the
/// doubles that crossed between ranks and the messages.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct Traffic {
    pub ranks: usize,
    pub calls: u64,
    /// Doubles sent to rank 0 and back, all ranks together.
    pub doubles: u64,
    pub messages: u64,
    /// Wall seconds this rank spent in the exchange, rank 0's zone step excluded.
    pub seconds: f64,
}

/// The hand-over of T's atoms on a rank of `world` (of more than one rank): rank 0 steps the
/// zone for all, the others send their atoms and take back what it made of them.
pub struct Exchange {
    world: World,
    picker: Picker,
    pub traffic: Traffic,
}

impl Exchange {
    /// The exchange of `zone`'s atoms over `world`.
    pub fn new(zone: &TransitionZone, world: World) -> Self {
        let traffic = Traffic { ranks: world.size(), ..Default::default() };
        Exchange { picker: Picker::new(zone), world, traffic }
    }

    /// One call of the callback on this rank: `step` (rank 0 only) runs the zone's step on
    /// every rank's atoms gathered as one.
    pub fn step(&mut self, s: &mut ExternalStep<'_>, step: impl FnOnce(&mut ExternalStep<'_>) -> CallbackResult) -> CallbackResult {
        let (world, t) = (&self.world, &mut self.traffic);
        let t0 = std::time::Instant::now();
        let (picked, every) = self.picker.pick(s);
        let mine = pack(s, &picked, every);
        if !world.is_root() {
            world.send(0, ATOMS, &mine)?;
            let reply = world.receive(0, REPLY)?;
            t.calls += 1;
            t.seconds += t0.elapsed().as_secs_f64();
            if reply[0] != 0.0 {
                return Err("rank 0's coupler stopped this step (its message is rank 0's)".into());
            }
            unpack_reply(s, &picked, &reply[1..]);
            return Ok(());
        }
        let mut messages = vec![mine];
        for r in 1..world.size() {
            messages.push(world.receive(r, ATOMS)?);
        }
        let mut g = Gathered::of(&messages);
        let t_zone = std::time::Instant::now();
        let mut gathered = ExternalStep { timestep: s.timestep, ids: &g.ids, x: &mut g.x, v: &mut g.v, f: &mut g.f };
        let outcome = catch_unwind(AssertUnwindSafe(|| step(&mut gathered))).unwrap_or_else(|p| {
            let text = p.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| p.downcast_ref::<String>().cloned());
            Err(format!("panicked: {}", text.as_deref().unwrap_or("(no message)")).into())
        });
        let zone_seconds = t_zone.elapsed().as_secs_f64();
        let status = if outcome.is_ok() { 0.0 } else { 1.0 };
        let mut doubles = messages.iter().skip(1).map(|m| m.len() as u64).sum::<u64>();
        for r in 1..world.size() {
            let reply = g.reply(r, status);
            doubles += reply.len() as u64;
            world.send(r, REPLY, &reply)?;
        }
        if outcome.is_ok() {
            let own: Vec<f64> = g.reply(0, status);
            unpack_reply(s, &picked, &own[1..]);
        }
        t.calls += 1;
        t.doubles += doubles;
        t.messages += 2 * (world.size() as u64 - 1);
        t.seconds += t0.elapsed().as_secs_f64() - zone_seconds;
        outcome
    }
}
