//! A tiny 1-D velocity-Verlet driver of one normal contact through a [`ContactLaw`].
//!
//! Body `i` sits at x > 0 and moves towards `j` (a sphere at lower x, or a fixed wall at
//! x = 0), so the normal n from `j` to `i` is +x. The contact starts touching (δ = 0) with
//! the given approach speed, and the run ends when the bodies separate. Order per step
//! (LAMMPS `fix nve/sphere`): v += dt/2 · F/m; x += dt v; F = law(x, v_half); v += dt/2 · F/m.

use glam::DVec3;

use crate::physics::{ContactKinematics, ContactLaw};

/// The partner of body `i`.
#[derive(Debug, Clone, Copy)]
pub(super) enum Partner {
    /// A free sphere of mass (kg) and radius (m).
    Sphere { mass: f64, radius: f64 },
    /// A fixed wall (wall convention: R* = r_i, m* = m_i).
    Wall,
}

/// One impact.
#[derive(Debug, Clone, Copy)]
pub(super) struct Impact {
    /// Mass (kg) and radius (m) of `i`.
    pub mass: f64,
    pub radius: f64,
    pub partner: Partner,
    /// Material indices of `i` and `j`.
    pub materials: (u16, u16),
    /// Relative approach speed (m/s), > 0.
    pub speed: f64,
}

/// What the impact measured.
#[derive(Debug, Clone, Copy)]
pub(super) struct ImpactResult {
    /// Largest overlap (m).
    pub max_overlap: f64,
    /// Largest normal force (N).
    pub max_force: f64,
    /// Contact duration (s), end interpolated linearly on δ.
    pub duration: f64,
    /// Ratio of separation to approach speeds.
    pub restitution: f64,
}

impl Impact {
    /// Effective mass m* (kg) and radius R* (m).
    pub(super) fn effective(&self) -> (f64, f64) {
        match self.partner {
            Partner::Sphere { mass, radius } => (
                self.mass * mass / (self.mass + mass),
                self.radius * radius / (self.radius + radius),
            ),
            Partner::Wall => (self.mass, self.radius),
        }
    }

    /// Runs the impact with step `dt` (s); panics after `max_steps`.
    pub(super) fn run<L: ContactLaw>(&self, law: &L, dt: f64, max_steps: usize) -> ImpactResult {
        let (m_eff, r_eff) = self.effective();
        let (mj, rj) = match self.partner {
            Partner::Sphere { mass, radius } => (mass, radius),
            Partner::Wall => (f64::INFINITY, 0.0),
        };
        let reach = self.radius + rj;
        // Split the approach speed by momentum so the centre of mass is at rest.
        let (mut vi, mut vj) = match self.partner {
            Partner::Sphere { mass, .. } => {
                let vi = -self.speed * mass / (self.mass + mass);
                (vi, vi + self.speed)
            }
            Partner::Wall => (-self.speed, 0.0),
        };
        let (mut xi, mut xj) = (reach, 0.0);
        let mut f = 0.0;
        let mut history = L::History::default();
        let mut res = ImpactResult {
            max_overlap: 0.0,
            max_force: 0.0,
            duration: f64::NAN,
            restitution: f64::NAN,
        };
        let mut prev_overlap = 0.0;
        for step in 1..=max_steps {
            vi += 0.5 * dt * f / self.mass;
            vj -= 0.5 * dt * f / mj;
            xi += dt * vi;
            xj += dt * vj;
            let distance = xi - xj;
            let overlap = reach - distance;
            if overlap <= 0.0 {
                // Separated: interpolate the crossing between the last two steps.
                let t0 = (step - 1) as f64 * dt;
                res.duration = t0 + dt * prev_overlap / (prev_overlap - overlap);
                // The second half-kick sees no force: the velocities are final.
                res.restitution = (vi - vj) / self.speed;
                return res;
            }
            let k = ContactKinematics {
                n: DVec3::X,
                overlap,
                distance,
                r_eff,
                m_eff,
                v_rel: DVec3::new(vi - vj, 0.0, 0.0),
                w_lever: DVec3::ZERO,
                w_rel: DVec3::ZERO,
                wall: false,
            };
            let cf = law.force(self.materials.0, self.materials.1, &k, &mut history, dt);
            f = cf.force.x;
            vi += 0.5 * dt * f / self.mass;
            vj -= 0.5 * dt * f / mj;
            res.max_overlap = res.max_overlap.max(overlap);
            res.max_force = res.max_force.max(f);
            prev_overlap = overlap;
        }
        panic!("impact did not end within {max_steps} steps");
    }
}
