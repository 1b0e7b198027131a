//! The end of a step: the step size, the pressure solve that needs it, the move (symplectic
//! Euler, v += a dt, x += (v + ε v_xsph) dt, box walls) and the checks of the new state.

use std::time::Instant;

use rayon::prelude::*;

use super::{Halo, Peers, StepReport, World, MAX_DISPLACEMENT};
use crate::boundary::BoxWalls;
use crate::emitters::Zone;
use crate::error::{blow_up_hint, SimError};
use crate::forces::shifting::Shift;
use crate::neighbors::Periodicity;
use crate::params::TimeStep;
use crate::solver::SolverReport;
use crate::vector::Vector;

/// The largest speed, acceleration and density of the fluid before the move, the sum of its
/// compression, Σ max(ρ − ρ0, 0), and the particles counted.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Maxima {
    pub speed: f32,
    pub acceleration: f32,
    pub density: f32,
    pub excess: f64,
    pub count: usize,
    /// How many particles' (ρ − ρ0)/ρ0 falls in each of [`ErrorHistogram`]'s bins.
    pub errors: ErrorHistogram,
}

/// Octaves of density error the histogram spans, 2⁻²⁰ (about 10⁻⁶) to 1.
const OCTAVES: usize = 20;
/// Bins per octave: bin f of an octave [2^k, 2^(k+1)) holds [2^k(1 + f/8), 2^k(1 + (f+1)/8)).
const PER_OCTAVE: usize = 8;
/// The bins: one at or below 2⁻²⁰ (compression none or negligible), the octaves', one from 1 up.
pub(crate) const ERROR_BINS: usize = OCTAVES * PER_OCTAVE + 2;

/// A histogram of the particles' density errors e = (ρ − ρ0)/ρ0 on bins logarithmic in e,
/// read off the float's exponent and leading mantissa bits (no logarithm per particle), for
/// the 99th percentile beside the maximum. Integer counts: the same sums in any order, so on
/// any number of threads or ranks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ErrorHistogram(pub [u32; ERROR_BINS]);

impl Default for ErrorHistogram {
    fn default() -> Self {
        Self([0; ERROR_BINS])
    }
}

impl ErrorHistogram {
    /// The bin of error `e`: 0 up to 2⁻²⁰ (and for NaN), then PER_OCTAVE per octave.
    #[inline(always)]
    fn bin(e: f32) -> usize {
        if e.is_nan() || e <= 0.0 {
            return 0;
        }
        let bits = e.to_bits();
        let exponent = (bits >> 23) as i32 - 127;
        let fraction = ((bits >> (23 - 3)) & 7) as i32;
        (((exponent + OCTAVES as i32) * PER_OCTAVE as i32 + fraction + 1).clamp(0, ERROR_BINS as i32 - 1)) as usize
    }

    /// The upper edge of bin `k` (the largest error it holds).
    fn upper(k: usize) -> f32 {
        if k == 0 {
            return 0.0;
        }
        let octave = (k - 1) / PER_OCTAVE;
        let fraction = (k - 1) % PER_OCTAVE;
        2f32.powi(octave as i32 - OCTAVES as i32) * (1.0 + (fraction + 1) as f32 / PER_OCTAVE as f32)
    }

    #[inline(always)]
    pub(crate) fn add(&mut self, e: f32) {
        self.0[Self::bin(e)] += 1;
    }

    pub(crate) fn merge(mut self, other: &Self) -> Self {
        for (a, b) in self.0.iter_mut().zip(&other.0) {
            *a += b;
        }
        self
    }

    /// The error below which the fraction `q` of the particles lie, as the upper edge of its
    /// bin (high by at most the bin's width, an eighth of its octave's lower edge); 0 for an
    /// empty histogram or where that many are not compressed.
    pub(crate) fn quantile(&self, q: f64) -> f32 {
        let total: u64 = self.0.iter().map(|&c| c as u64).sum();
        let wanted = (q * total as f64).ceil() as u64;
        let mut seen = 0u64;
        for (k, &c) in self.0.iter().enumerate() {
            seen += c as u64;
            if seen >= wanted && total > 0 {
                return if k == ERROR_BINS - 1 { f32::INFINITY } else { Self::upper(k) };
            }
        }
        0.0
    }
}

/// Particles per task of the move.
const MOVE_CHUNK: usize = 1024;

/// The reduction of the move.
#[derive(Clone, Copy)]
pub(crate) struct Moved {
    pub contacts: usize,
    pub max_speed2: f32,
    /// The smallest id with a non-finite state, and whether its position is.
    pub bad_id: u32,
    pub bad_position: bool,
    pub escaped: usize,
    /// The smallest id outside an open domain, and where it is.
    pub escaped_id: u32,
    pub escaped_at: [f32; 3],
}

impl Moved {
    pub const EMPTY: Self = Self {
        contacts: 0,
        max_speed2: 0.0,
        bad_id: u32::MAX,
        bad_position: false,
        escaped: 0,
        escaped_id: u32::MAX,
        escaped_at: [0.0; 3],
    };
    #[inline(always)]
    pub fn merge(a: Self, b: Self) -> Self {
        let bad = if a.bad_id <= b.bad_id { &a } else { &b };
        let escaped = if a.escaped_id <= b.escaped_id { &a } else { &b };
        Self {
            contacts: a.contacts + b.contacts,
            max_speed2: a.max_speed2.max(b.max_speed2),
            bad_id: bad.bad_id,
            bad_position: bad.bad_position,
            escaped: a.escaped + b.escaped,
            escaped_id: escaped.escaped_id,
            escaped_at: escaped.escaped_at,
        }
    }
}

/// What the move of one step applies to each particle.
struct Mover<'a, V: Vector> {
    dt: f32,
    /// The solver already set the step's velocities (and put XSPH into them).
    corrected: bool,
    shift: Option<Shift>,
    gradients: &'a [V],
    eps: f32,
    walls: Option<BoxWalls<V>>,
    /// The grid's box: a particle outside it without walls has escaped.
    lo: V,
    hi: V,
    images: Periodicity<V>,
    periodic: bool,
    /// The emitters' held zones: a particle in one moves at its velocity.
    zones: &'a [Zone<V>],
}

impl<V: Vector> Mover<'_, V> {
    /// Moves particle `k` (at `x` with velocity `v`, acceleration `a`, XSPH correction
    /// `smooth`, id `id`) and adds what the checks need to `out`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn particle(&self, k: usize, x: &mut V, v: &mut V, a: V, smooth: V, id: u32, out: &mut Moved) {
        let dt = self.dt;
        if let Some(zone) = self.zones.iter().find(|z| z.holds(*x)) {
            *v = zone.velocity;
            *x += *v * dt;
        } else {
            self.free(k, x, v, a, smooth);
        }
        if let Some(w) = &self.walls {
            out.contacts += usize::from(w.collide(x, v));
        } else if (0..V::DIM).any(|k| !(x.get(k) >= self.lo.get(k) && x.get(k) <= self.hi.get(k))) {
            out.escaped += 1;
            if id < out.escaped_id {
                out.escaped_id = id;
                out.escaped_at = x.to_xyz();
            }
        }
        if !(x.is_finite() && v.is_finite()) && id < out.bad_id {
            out.bad_id = id;
            out.bad_position = !x.is_finite();
        }
        out.max_speed2 = out.max_speed2.max(v.length_squared());
    }

    /// The move of a particle no emitter holds: v += a dt (unless corrected), the XSPH term and
    /// the shift, the periodic wrap.
    #[inline(always)]
    fn free(&self, k: usize, x: &mut V, v: &mut V, a: V, smooth: V) {
        let dt = self.dt;
        if !self.corrected {
            *v += a * dt;
        }
        let displacement = match &self.shift {
            Some(shift) => shift.of(self.gradients[k]),
            None => V::ZERO,
        };
        let smooth = if self.corrected { V::ZERO } else { smooth * self.eps };
        *x += (*v + smooth) * dt + displacement;
        if self.periodic {
            *x = self.images.wrap(*x);
        }
    }
}

impl<V: Vector> World<V> {
    /// Chooses dt, lets the solver correct the velocities (DFSPH's density solve), moves the
    /// particles and checks the new state.
    pub(super) fn advance<H: Halo<V>>(
        &mut self,
        solver_report: &mut Option<SolverReport>,
        halo: &mut H,
    ) -> Result<StepReport, SimError> {
        let maxima = halo.maxima(self.maxima())?;
        let dt = self.time_step(&maxima)?;
        let solve_start = Instant::now();
        let context = (self.params.time_step, self.step, self.time);
        let peers = &mut Peers { halo, ghost: &self.ghost };
        let corrected = self.solver.correct(&mut self.fluid, &self.forces, dt, solver_report, context, peers)?;
        self.correction_time = solve_start.elapsed();
        if corrected && self.loads.is_some() {
            self.solver_loads(dt);
        }
        let moved = halo.moved(self.move_particles(dt, maxima.speed, corrected))?;
        self.step += 1;
        self.time += dt as f64;
        let new_speed = self.check(&moved, dt)?;
        let rest = self.params.rest_density;
        let n = maxima.count.max(1);
        Ok(StepReport {
            step: self.step,
            time: self.time,
            dt,
            max_speed: new_speed,
            max_acceleration: maxima.acceleration,
            max_density_error: (maxima.density - rest) / rest,
            p99_density_error: maxima.errors.quantile(0.99),
            mean_density_error: (maxima.excess / n as f64 / rest as f64) as f32,
            wall_contacts: moved.contacts,
            fluid_pairs: self.solver.fluid_pairs(&self.neighborhoods, self.fluid.len()),
            boundary_pairs: self.neighborhoods.boundary.pair_count(),
            outside_grid: self.grid.outside(),
            rebuilt: false,
            pressure_solver: None,
        })
    }

    fn maxima(&self) -> Maxima {
        let rest = self.params.rest_density;
        let (v, a, rho) = (&self.fluid.velocity, &self.fluid.acceleration, &self.fluid.density);
        let ghost = &self.ghost;
        // In chunks with a plain loop inside (see `move_particles`).
        let inv_rest = 1.0 / rest;
        let (max_speed2, max_accel2, max_rho, sum_excess, errors) = v
            .par_chunks(MOVE_CHUNK)
            .zip(a.par_chunks(MOVE_CHUNK))
            .zip(rho.par_chunks(MOVE_CHUNK))
            .enumerate()
            .map(|(c, ((v, a), rho))| {
                let mut out = (0.0f32, 0.0f32, f32::NEG_INFINITY, 0.0f64, ErrorHistogram::default());
                let mut add = |v: &V, a: &V, rho: f32| {
                    out.0 = out.0.max(v.length_squared());
                    out.1 = out.1.max(a.length_squared());
                    out.2 = out.2.max(rho);
                    out.3 += (rho - rest).max(0.0) as f64;
                    out.4.add((rho - rest) * inv_rest);
                };
                if ghost.is_empty() {
                    for ((v, a), &rho) in v.iter().zip(a).zip(rho) {
                        add(v, a, rho);
                    }
                } else {
                    let ghosts = &ghost[c * MOVE_CHUNK..c * MOVE_CHUNK + v.len()];
                    for (((v, a), &rho), _) in v.iter().zip(a).zip(rho).zip(ghosts).filter(|(_, &g)| !g) {
                        add(v, a, rho);
                    }
                }
                out
            })
            .reduce(
                || (0.0, 0.0, f32::NEG_INFINITY, 0.0, ErrorHistogram::default()),
                |x, y| (x.0.max(y.0), x.1.max(y.1), x.2.max(y.2), x.3 + y.3, x.4.merge(&y.4)),
            );
        let count = if ghost.is_empty() { self.fluid.len() } else { ghost.iter().filter(|&&g| !g).count() };
        Maxima {
            speed: max_speed2.sqrt(),
            acceleration: max_accel2.sqrt(),
            density: max_rho,
            excess: sum_excess,
            count,
            errors,
        }
    }

    /// The step size: the fixed one, or the adaptive rule's (the stability limits of
    /// [`crate::params::Parameters::step_limits`], the capillary limit, the solver's cap).
    fn time_step(&self, maxima: &Maxima) -> Result<f32, SimError> {
        let (cfl, min, max) = match self.params.time_step {
            TimeStep::Fixed(dt) => return Ok(dt),
            TimeStep::Adaptive { cfl, min, max } => (cfl, min, max),
        };
        let mut bound = self.params.step_limits(cfl, maxima.speed, maxima.acceleration).min();
        let capillary = self.params.capillary_step();
        if capillary.is_finite() {
            bound = bound.min(capillary);
        }
        if bound.is_nan() || bound < min {
            return Err(SimError::TimeStepTooSmall {
                step: self.step + 1,
                time: self.time,
                required: bound,
                minimum: min,
                speed: maxima.speed,
                acceleration: maxima.acceleration,
                hint: blow_up_hint(&self.params.solver),
            });
        }
        Ok(match self.solver.step_cap() {
            Some(cap) => bound.min(max).min(cap.max(min)),
            None => bound.min(max),
        })
    }

    /// Symplectic Euler over `dt` (v += a dt unless the solver already `corrected` the
    /// velocities, x += (v + ε v_xsph) dt, the XSPH term then already in v), the shift, the
    /// periodic wrap and the box walls.
    fn move_particles(&mut self, dt: f32, max_speed: f32, corrected: bool) -> Moved {
        let mut zones = std::mem::take(&mut self.zones);
        match &self.openings {
            Some(openings) => openings.zones(self.time, &mut zones),
            None => zones.clear(),
        }
        let mover = Mover {
            dt,
            corrected,
            shift: self.forces.shift(&self.params, max_speed, dt, self.fluid.len()),
            gradients: &self.forces.shift,
            eps: self.params.forces.xsph,
            walls: self.walls,
            lo: self.grid_lo,
            hi: self.grid_hi,
            images: self.images,
            periodic: self.images.any(),
            zones: &zones,
        };
        let xsph = &self.forces.xsph;
        let ghost = &self.ghost;
        let fluid = &mut self.fluid;
        let (acceleration, id) = (&fluid.acceleration, &fluid.id);
        // In chunks with a plain loop inside, so the per-particle body inlines; the reduction
        // (sums of counts, maxima, minima) does not depend on how the particles are grouped.
        let moved = fluid
            .position
            .par_chunks_mut(MOVE_CHUNK)
            .zip(fluid.velocity.par_chunks_mut(MOVE_CHUNK))
            .enumerate()
            .map(|(c, (xs, vs))| {
                let mut out = Moved::EMPTY;
                let particles = xs.iter_mut().zip(vs.iter_mut()).enumerate().map(|(o, p)| (c * MOVE_CHUNK + o, p));
                if ghost.is_empty() {
                    for (k, (x, v)) in particles {
                        mover.particle(k, x, v, acceleration[k], xsph[k], id[k], &mut out);
                    }
                } else {
                    // A ghost moves too (its owner's move overwrites it), but is not counted.
                    let mut ignored = Moved::EMPTY;
                    for (k, (x, v)) in particles {
                        let sink = if ghost[k] { &mut ignored } else { &mut out };
                        mover.particle(k, x, v, acceleration[k], xsph[k], id[k], sink);
                    }
                }
                out
            })
            .reduce(|| Moved::EMPTY, Moved::merge);
        self.zones = zones;
        moved
    }

    /// The checks of the moved state (after the step's count and time advanced): non-finite
    /// values, a CFL violation, particles that left an open domain. Returns the largest speed.
    fn check(&self, moved: &Moved, dt: f32) -> Result<f32, SimError> {
        let h = self.params.support_radius;
        if moved.bad_id != u32::MAX {
            let quantity = if moved.bad_position { "position" } else { "velocity" };
            return Err(SimError::NonFinite {
                step: self.step,
                time: self.time,
                particle: moved.bad_id,
                quantity,
                hint: blow_up_hint(&self.params.solver),
            });
        }
        let new_speed = moved.max_speed2.sqrt();
        let fraction = new_speed * dt / h;
        if fraction.is_nan() || fraction > MAX_DISPLACEMENT {
            return Err(SimError::CflViolation {
                step: self.step,
                time: self.time,
                dt,
                speed: new_speed,
                fraction,
                limit: MAX_DISPLACEMENT,
                hint: blow_up_hint(&self.params.solver),
            });
        }
        if moved.escaped > 0 {
            return Err(SimError::Escaped {
                step: self.step,
                time: self.time,
                count: moved.escaped,
                particle: moved.escaped_id,
                position: moved.escaped_at,
            });
        }
        Ok(new_speed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_error_histogram_puts_each_error_in_its_bin_and_reads_the_percentile_high_by_under_a_bin() {
        // Every bin's upper edge lies in the next bin, and each bin holds its own lower edge.
        for k in 1..ERROR_BINS - 1 {
            let upper = ErrorHistogram::upper(k);
            assert_eq!(ErrorHistogram::bin(upper), k + 1, "bin {k}");
            assert_eq!(ErrorHistogram::bin(upper * (1.0 - 1e-6)), k, "bin {k}");
        }
        assert_eq!(ErrorHistogram::bin(-0.01), 0);
        assert_eq!(ErrorHistogram::bin(f32::NAN), 0);
        assert_eq!(ErrorHistogram::bin(1e-7), 0);
        assert_eq!(ErrorHistogram::bin(2.0), ERROR_BINS - 1);
        // 10,000 errors spread over four decades: the 99th percentile to within a bin above.
        let errors: Vec<f32> = (0..10_000).map(|k| 1e-5 * 10f32.powf(4.0 * k as f32 / 10_000.0)).collect();
        let mut h = ErrorHistogram::default();
        let mut other = ErrorHistogram::default();
        for (k, &e) in errors.iter().enumerate() {
            if k % 2 == 0 {
                h.add(e)
            } else {
                other.add(e)
            }
        }
        let h = h.merge(&other);
        let exact = errors[9_899];
        let read = h.quantile(0.99);
        assert!(read >= exact && read <= exact * 1.126, "{read} against {exact}");
        // Mostly uncompressed particles: 0; an empty histogram: 0.
        let mut calm = ErrorHistogram::default();
        (0..995).for_each(|_| calm.add(-1e-3));
        (0..5).for_each(|_| calm.add(0.05));
        assert_eq!(calm.quantile(0.99), 0.0);
        assert_eq!(ErrorHistogram::default().quantile(0.99), 0.0);
    }
}
