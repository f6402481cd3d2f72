//! What a scene leaves out: which passes each example scene runs, and what
//! a step costs with and without the machinery it does not use.
//!
//! For each scene: the cost of a step as loaded (only the force groups,
//! colliders and passes it uses), then with each unused piece switched on
//! the way a scene that needed it would have it:
//!
//! * **collision pass** (scene without planes): a plane far below
//!   everything (`y = −10⁶` m) and the [`Colliding`] stepper, so the
//!   contact test runs in every evaluation and the impact scan every step,
//!   finding nothing;
//! * **spatial grid** (scene without `Pair` elements): a pair force on
//!   every particle with zero stiffness ([`SoftRepulsion`]) reaching the
//!   smallest initial distance between two particles, so the grid is
//!   rebuilt and scanned in every evaluation at the scene's own scale
//!   while the motion stays exactly the same (every pair force is zero);
//! * **second derivatives** (explicit integrator): the force Jacobians
//!   `∂f/∂x`, `∂f/∂v` (generated second derivatives for energy forces)
//!   assembled every step, as an implicit integrator needs them.
//!
//! Costs are medians over `repeats` runs of `steps` steps.

use crate::scene::LoadedScene;
use crate::stepper::Stepper;
use phasespace_sim::collide::{Colliding, PlaneCollider, Policy};
use phasespace_sim::force::{JacobianSink, Stiffness};
use phasespace_sim::integrate::Integrator;
use phasespace_sim::spatial::{PairForce, SoftRepulsion};
use phasespace_sim::{Matrix3, ParticleSystem, Vec3};
use std::time::Instant;

/// One scene's line of the table.
#[derive(Clone, Debug)]
pub struct Row {
    /// Scene name.
    pub scene: String,
    /// `(pass, what runs)`.
    pub passes: Vec<(String, String)>,
    /// Microseconds per step as loaded.
    pub base_us: f64,
    /// With a collision pass added (`None` when the scene has planes).
    pub with_collisions_us: Option<f64>,
    /// With an idle spatial grid added (`None` when the scene has pair
    /// interactions).
    pub with_grid_us: Option<f64>,
    /// With the Jacobians assembled every step.
    pub with_jacobians_us: f64,
}

struct Count(usize);

impl JacobianSink for Count {
    fn add_block(&mut self, _i: usize, _j: usize, dfdx: &Matrix3<f64>, dfdv: &Matrix3<f64>) {
        // Touch the blocks so that the assembly is not optimised away.
        self.0 += usize::from(dfdx[(0, 0)].is_finite() && dfdv[(0, 0)].is_finite());
    }
}

fn time_steps(
    sys: &ParticleSystem,
    make: &dyn Fn(&ParticleSystem) -> Box<dyn Integrator>,
    dt: f64,
    steps: usize,
    repeats: usize,
    jacobians: bool,
) -> f64 {
    let mut walls = Vec::new();
    for _ in 0..repeats.max(1) {
        let mut s = sys.clone();
        let mut m = make(&s);
        let mut sink = Count(0);
        let start = Instant::now();
        for _ in 0..steps {
            if m.step(&mut s, dt).is_err() {
                break;
            }
            if jacobians {
                s.add_force_jacobians(Stiffness::Definite, &mut sink);
            }
        }
        walls.push(start.elapsed().as_secs_f64() / steps as f64 * 1e6);
        std::hint::black_box(sink.0);
    }
    walls.sort_by(f64::total_cmp);
    walls[walls.len() / 2]
}

/// The smallest distance between two particles (m; 1 with fewer than two
/// or when all coincide), `O(n²)`: example scenes are small.
fn smallest_distance(sys: &ParticleSystem) -> f64 {
    let x = sys.positions();
    let mut best = f64::INFINITY;
    for (i, a) in x.iter().enumerate() {
        for b in &x[i + 1..] {
            let d = (a - b).norm();
            if d > 0.0 {
                best = best.min(d);
            }
        }
    }
    if best.is_finite() {
        best
    } else {
        1.0
    }
}

/// Measure one loaded scene.
pub fn measure(loaded: &LoadedScene, steps: usize, repeats: usize) -> Row {
    let settings = loaded.scene.integrator.clone();
    let sys = &loaded.system;
    let dt = settings.dt;
    let stepper = Stepper::new(&settings, sys).expect("the scene loaded");
    let passes = crate::run::passes(&loaded.scene, sys, &stepper);
    let plain = |s: &ParticleSystem| -> Box<dyn Integrator> {
        Box::new(Stepper::new(&settings, s).expect("the scene loaded"))
    };
    let base_us = time_steps(sys, &plain, dt, steps, repeats, false);
    let with_collisions_us = sys.planes().is_empty().then(|| {
        let mut far = sys.clone();
        far.add_plane(
            PlaneCollider::new(Vec3::new(0.0, -1e6, 0.0), Vec3::y(), 0.5).expect("valid plane"),
        );
        let colliding = |s: &ParticleSystem| -> Box<dyn Integrator> {
            let method = crate::stepper::Method::new(&settings).expect("the scene loaded");
            let _ = s;
            Box::new(Colliding::new(method, Policy::Rollback))
        };
        time_steps(&far, &colliding, dt, steps, repeats, false)
    });
    let uses_grid = loaded
        .scene
        .elements
        .iter()
        .any(|e| matches!(e, crate::scene::Element::Pair { .. }));
    let with_grid_us = (!uses_grid).then(|| {
        let mut idle = sys.clone();
        let law = SoftRepulsion::new(0.0, smallest_distance(sys)).expect("valid law");
        idle.add_force(PairForce::new(law)).expect("valid force");
        time_steps(&idle, &plain, dt, steps, repeats, false)
    });
    let with_jacobians_us = time_steps(sys, &plain, dt, steps, repeats, true);
    Row {
        scene: loaded.scene.name.clone(),
        passes,
        base_us,
        with_collisions_us,
        with_grid_us,
        with_jacobians_us,
    }
}
