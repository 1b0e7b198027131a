//! The fluid's per-particle arrays, as a structure of arrays.

use crate::vector::Vector;

/// Fluid particles. Every array has one entry per particle, in the neighbour grid's cell order
/// (which changes every step); [`Fluid::id`] is the particle's original index and never changes.
/// Without emitters and sinks the ids are 0 to n − 1; with them, distinct and increasing in the
/// order the particles were created ([`crate::emitters`]).
#[derive(Debug, Clone)]
pub struct Fluid<V: Vector> {
    /// Positions x (m).
    pub position: Vec<V>,
    /// Velocities v (m/s).
    pub velocity: Vec<V>,
    /// Accelerations a (m/s²) of the last step.
    pub acceleration: Vec<V>,
    /// SPH densities ρ (kg/m³) of the last step.
    pub density: Vec<f32>,
    /// Pressures p (Pa) of the last step.
    pub pressure: Vec<f32>,
    /// Original index of each particle.
    pub id: Vec<u32>,
    /// Mass of every particle (kg).
    pub mass: f32,
}

impl<V: Vector> Fluid<V> {
    /// Particles at rest at `positions`, each of mass `mass`, at density `rest_density`.
    pub fn new(positions: Vec<V>, mass: f32, rest_density: f32) -> Self {
        let n = positions.len();
        Self {
            position: positions,
            velocity: vec![V::ZERO; n],
            acceleration: vec![V::ZERO; n],
            density: vec![rest_density; n],
            pressure: vec![0.0; n],
            id: (0..n as u32).collect(),
            mass,
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// True when there are no particles.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Total mass, particle count × particle mass (exactly conserved: neither changes, unless
    /// emitters and sinks create and remove particles).
    pub fn total_mass(&self) -> f64 {
        self.len() as f64 * self.mass as f64
    }

    /// Kinetic energy Σ ½ m |v|² (J).
    pub fn kinetic_energy(&self) -> f64 {
        0.5 * self.mass as f64 * self.velocity.iter().map(|v| v.length_squared() as f64).sum::<f64>()
    }

    /// Potential energy −Σ m g·x in the acceleration field `gravity` (J).
    pub fn potential_energy(&self, gravity: V) -> f64 {
        -(self.mass as f64) * self.position.iter().map(|&x| gravity.dot(x) as f64).sum::<f64>()
    }

    /// The slots of the particles in ascending id order: `slots_by_id()[i]` holds the particle
    /// with the i-th smallest id (the particle of id i when the ids are 0 to n − 1).
    pub fn slots_by_id(&self) -> Vec<usize> {
        let n = self.len();
        let dense = self.id.iter().all(|&id| (id as usize) < n);
        if dense {
            let mut slots = vec![0; n];
            for (k, &id) in self.id.iter().enumerate() {
                slots[id as usize] = k;
            }
            slots
        } else {
            let mut slots: Vec<usize> = (0..n).collect();
            slots.sort_unstable_by_key(|&k| self.id[k]);
            slots
        }
    }

    /// Positions in the original particle order (by id).
    pub fn positions_by_id(&self) -> Vec<V> {
        self.by_id(&self.position)
    }

    /// Velocities in the original particle order (by id).
    pub fn velocities_by_id(&self) -> Vec<V> {
        self.by_id(&self.velocity)
    }

    fn by_id(&self, data: &[V]) -> Vec<V> {
        self.slots_by_id().into_iter().map(|k| data[k]).collect()
    }
}
