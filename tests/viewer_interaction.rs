//! Interaction tests of the viewer, driving the real UI code headless
//! through egui_kittest: pointer and key events go in, one
//! [`ViewerApp::ui`] call per frame, exactly as in the window.
//!
//! Each test states the property it checks: what a click, a drag, a grab
//! or a key press must do to the scene, checked against independent
//! references (the cursor's world position, the particles' live
//! distance, the closed-form motion of a critically damped spring).
//!
//! Run with `cargo test --release --features viewer-tests --test viewer_interaction`.
#![cfg(feature = "viewer-tests")]

use egui::{Key, Modifiers, PointerButton, Pos2};
use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use phasespace::sim::Vec3;
use phasespace::viewer::model::Control;
use phasespace::viewer::{Tool, ViewerApp};

/// A 1200×800 window at 60 frames per second.
fn harness(app: ViewerApp) -> Harness<'static, ViewerApp> {
    Harness::builder()
        .with_size(egui::vec2(1200.0, 800.0))
        .with_step_dt(1.0 / 60.0)
        .build_ui_state(|ui, app: &mut ViewerApp| app.ui(ui), app)
}

fn press(h: &mut Harness<'_, ViewerApp>, p: Pos2, button: PointerButton, modifiers: Modifiers) {
    h.hover_at(p);
    h.event(egui::Event::PointerButton {
        pos: p,
        button,
        pressed: true,
        modifiers,
    });
    h.step();
}

fn release(h: &mut Harness<'_, ViewerApp>, p: Pos2, button: PointerButton, modifiers: Modifiers) {
    h.event(egui::Event::PointerButton {
        pos: p,
        button,
        pressed: false,
        modifiers,
    });
    h.step();
}

fn click(h: &mut Harness<'_, ViewerApp>, p: Pos2) {
    press(h, p, PointerButton::Primary, Modifiers::NONE);
    release(h, p, PointerButton::Primary, Modifiers::NONE);
}

/// A click with Ctrl held (the modifier state arrives as egui sees it from
/// a real keyboard: a modifiers change, then the button events).
fn ctrl_click(h: &mut Harness<'_, ViewerApp>, p: Pos2) {
    h.event(egui::Event::ModifiersChanged(Modifiers::COMMAND));
    press(h, p, PointerButton::Primary, Modifiers::COMMAND);
    release(h, p, PointerButton::Primary, Modifiers::COMMAND);
    h.event(egui::Event::ModifiersChanged(Modifiers::NONE));
    h.step();
}

/// Move the pointer from `a` to `b` in `n` frames, button held.
fn move_to(h: &mut Harness<'_, ViewerApp>, a: Pos2, b: Pos2, n: usize) {
    for k in 1..=n {
        h.hover_at(a + (b - a) * (k as f32 / n as f32));
        h.step();
    }
}

fn drag(h: &mut Harness<'_, ViewerApp>, a: Pos2, b: Pos2) {
    press(h, a, PointerButton::Primary, Modifiers::NONE);
    move_to(h, a, b, 8);
    release(h, b, PointerButton::Primary, Modifiers::NONE);
}

fn view_center(h: &Harness<'_, ViewerApp>) -> Pos2 {
    h.state().view_rect().expect("the view was drawn").center()
}

/// An empty scene without gravity and drag, so that nothing moves unless
/// the test moves it.
fn still_scene() -> ViewerApp {
    let mut app = ViewerApp::empty();
    app.set_forces(0.0, 0.0).unwrap();
    app.history.clear();
    app
}

/// A click on empty space adds one particle, at the world point under the
/// cursor, at rest, in both the model and the running system.
#[test]
fn click_adds_particle_under_cursor() {
    let mut h = harness(ViewerApp::empty());
    let p = view_center(&h) + egui::vec2(120.0, -80.0);
    let expected = h.state().world_at(p).unwrap();
    click(&mut h, p);
    let app = h.state();
    assert_eq!(app.model.particles().len(), 1);
    let x = app.runner.system().positions()[0];
    assert!(
        (x - expected).norm() < 1e-9,
        "particle at {x}, cursor at {expected}"
    );
    assert_eq!(app.runner.system().velocities()[0], Vec3::zeros());
    // A second click elsewhere adds a second one.
    click(&mut h, p + egui::vec2(-200.0, 50.0));
    assert_eq!(h.state().model.particles().len(), 2);
}

/// A drag from one particle to another adds a spring whose rest length is
/// the particles' *current* distance: here after the scene has fallen under
/// gravity for a while, so it differs from their initial distance.
#[test]
fn drag_adds_spring_with_current_distance_as_rest_length() {
    let mut h = harness(ViewerApp::empty());
    let c = view_center(&h);
    click(&mut h, c + egui::vec2(-150.0, 0.0));
    click(&mut h, c + egui::vec2(150.0, -60.0));
    // Fix the first particle, let the second fall, then pause.
    let a = h.state().screen_of(0).unwrap();
    ctrl_click(&mut h, a);
    h.key_press(Key::Space);
    h.run_steps(10);
    h.key_press(Key::Space);
    h.step();
    let app = h.state();
    assert!(!app.runner.running);
    let x = app.runner.system().positions();
    let current = (x[0] - x[1]).norm();
    let initial = (app.model.particles()[0].x - app.model.particles()[1].x).norm();
    assert!((current - initial).abs() > 1e-3, "the scene did not move");
    let (from, to) = (app.screen_of(0).unwrap(), app.screen_of(1).unwrap());
    drag(&mut h, from, to);
    let app = h.state();
    let springs: Vec<_> = app.model.springs().copied().collect();
    assert_eq!(springs.len(), 1, "one spring");
    assert_eq!((springs[0].a, springs[0].b), (0, 1));
    assert!(
        (springs[0].rest - current).abs() < 1e-12,
        "rest {} vs current distance {current}",
        springs[0].rest
    );
    assert_eq!(
        app.model.particles().len(),
        2,
        "no particle added by the drag"
    );
    // The running system has the spring too, at rest: no elastic energy.
    let e = app.runner.system().energy();
    assert!(e.elastic.abs() < 1e-9, "elastic energy {}", e.elastic);
}

/// A grab pulls the particle through the damped mouse spring: it is never
/// set to the cursor (after one frame it has moved only a little), and it
/// approaches the cursor as a critically damped oscillator does,
/// `|x(t) − p| = d (1 + ωt) e^{−ωt}`, with `ω` the grab setting.
#[test]
fn grab_pulls_particle_through_mouse_spring() {
    let mut h = harness(still_scene());
    let c = view_center(&h);
    click(&mut h, c);
    h.state_mut().tool = Tool::Grab;
    let start = h.state().runner.system().positions()[0];
    let p0 = h.state().screen_of(0).unwrap();
    press(&mut h, p0, PointerButton::Primary, Modifiers::NONE);
    let target_px = p0 + egui::vec2(150.0, -100.0);
    move_to(&mut h, p0, target_px, 5);
    // Let the pointer come to rest (egui's pointer velocity decays to 0).
    h.run_steps(20);
    let app = h.state();
    let target = app.world_at(target_px).unwrap();
    let m = *app.runner.grabbed().expect("a grab is active");
    assert_eq!(m.particle, 0);
    assert!(
        (m.target - target).norm() < 1e-9,
        "target {} vs cursor {target}",
        m.target
    );
    assert_eq!(m.target_velocity, Vec3::zeros());
    assert_eq!(
        app.runner.system().positions()[0],
        start,
        "paused: the grab alone moves nothing"
    );
    let d = (target - start).norm();
    let omega = app.settings.grab_omega;
    // Run (Space, with the button still held) and watch.
    h.key_press(Key::Space);
    // Two references for the remaining fraction r = |x − p|/d: the closed
    // form of the continuous spring, and the scene's integrator
    // (symplectic Euler) applied by hand to the same 1-D equation
    // r'' = −ω² r − 2ω r', step by step.
    let dt = h.state().runner.dt();
    let (mut r, mut rdot, mut steps) = (1.0f64, 0.0f64, 0usize);
    let mut worst: f64 = 0.0;
    let mut worst_discrete: f64 = 0.0;
    let mut first_frame = None;
    for _ in 0..40 {
        h.step();
        let app = h.state();
        let t = app.runner.system().time();
        let x = app.runner.system().positions()[0];
        let remaining = (x - target).norm() / d;
        first_frame.get_or_insert((t, remaining));
        let closed = (1.0 + omega * t) * (-omega * t).exp();
        worst = worst.max((remaining - closed).abs());
        while (steps as f64) * dt < t - 0.5 * dt {
            rdot += dt * (-omega * omega * r - 2.0 * omega * rdot);
            r += dt * rdot;
            steps += 1;
        }
        worst_discrete = worst_discrete.max((remaining - r).abs());
    }
    assert!(
        worst_discrete < 1e-9,
        "deviation from symplectic Euler on the mouse spring: {worst_discrete}"
    );
    // The first frames (the Space press and release, then one more: 50 ms)
    // moved the particle only part of the way: a spring pulls, nothing
    // teleports.
    let (t1, first) = first_frame.unwrap();
    assert!(t1 <= 0.051, "first look at t = {t1}");
    assert!(
        first > 0.5,
        "moved {:.1} % of the way by t = {t1}: a teleport",
        100.0 * (1.0 - first)
    );
    assert!(first < 0.99, "did not move by t = {t1}");
    // A first-order method's global error here is O(h ω); h ω = 0.02.
    assert!(
        worst < 0.5 * omega * dt,
        "deviation from the critically damped closed form: {worst}"
    );
    let app = h.state();
    let x = app.runner.system().positions()[0];
    assert!(
        (x - target).norm() < 0.05 * d,
        "after 40 frames still {} m away",
        (x - target).norm()
    );
    release(&mut h, target_px, PointerButton::Primary, Modifiers::NONE);
    assert!(h.state().runner.grabbed().is_none(), "release lets go");
}

/// Ctrl-click toggles a particle fixed: while fixed it does not move under
/// gravity (a free neighbour falls), after a second Ctrl-click it falls too.
#[test]
fn ctrl_click_fixes_and_frees() {
    let mut h = harness(ViewerApp::empty());
    let c = view_center(&h);
    click(&mut h, c + egui::vec2(-100.0, 0.0));
    click(&mut h, c + egui::vec2(100.0, 0.0));
    let p = h.state().screen_of(0).unwrap();
    ctrl_click(&mut h, p);
    let app = h.state();
    assert_eq!(app.model.particles()[0].control, Control::Fixed);
    assert!(app.runner.system().is_controlled(0));
    assert_eq!(
        app.model.particles().len(),
        2,
        "a modifier-click adds nothing"
    );
    let before = app.runner.system().positions().to_vec();
    h.key_press(Key::Space);
    h.run_steps(10);
    let x = h.state().runner.system().positions().to_vec();
    assert_eq!(x[0], before[0], "the fixed particle moved");
    assert!(
        x[1].y < before[1].y - 1e-3,
        "the free particle did not fall"
    );
    h.key_press(Key::Space);
    h.step();
    let p = h.state().screen_of(0).unwrap();
    ctrl_click(&mut h, p);
    let app = h.state();
    assert_eq!(app.model.particles()[0].control, Control::Free);
    assert!(!app.runner.system().is_controlled(0));
    let y0 = app.runner.system().positions()[0].y;
    h.key_press(Key::Space);
    h.run_steps(10);
    assert!(
        h.state().runner.system().positions()[0].y < y0 - 1e-3,
        "freed particle does not fall"
    );
}

/// Undo reverts the last edit (Ctrl+Z and the Undo button), redo repeats
/// it, and several edits undo in reverse order.
#[test]
fn undo_and_redo_edits() {
    let mut h = harness(still_scene());
    let c = view_center(&h);
    click(&mut h, c + egui::vec2(-100.0, 0.0));
    click(&mut h, c + egui::vec2(100.0, 0.0));
    let (a, b) = (
        h.state().screen_of(0).unwrap(),
        h.state().screen_of(1).unwrap(),
    );
    drag(&mut h, a, b);
    assert_eq!(h.state().model.spring_count(), 1);
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    h.step();
    assert_eq!(
        h.state().model.spring_count(),
        0,
        "Ctrl+Z undoes the spring"
    );
    assert_eq!(h.state().model.particles().len(), 2);
    h.get_by_label("Undo").click();
    h.step();
    h.step();
    assert_eq!(
        h.state().model.particles().len(),
        1,
        "the Undo button undoes a particle"
    );
    assert_eq!(
        h.state().runner.system().len(),
        1,
        "the running system follows"
    );
    h.get_by_label("Redo").click();
    h.step();
    h.step();
    assert_eq!(h.state().model.particles().len(), 2, "redo");
    h.key_press_modifiers(Modifiers::COMMAND, Key::Y);
    h.step();
    assert_eq!(h.state().model.spring_count(), 1, "redo the spring");
}

/// Delete removes a particle with its springs; undo brings both back.
#[test]
fn delete_tool_removes_particle_and_its_springs() {
    let mut h = harness(still_scene());
    let c = view_center(&h);
    for dx in [-150.0, 0.0, 150.0] {
        click(&mut h, c + egui::vec2(dx, 0.0));
    }
    for (i, j) in [(0, 1), (1, 2)] {
        let (a, b) = (
            h.state().screen_of(i).unwrap(),
            h.state().screen_of(j).unwrap(),
        );
        drag(&mut h, a, b);
    }
    assert_eq!(h.state().model.spring_count(), 2);
    let x2 = h.state().runner.system().positions()[2];
    h.state_mut().tool = Tool::Delete;
    let p = h.state().screen_of(1).unwrap();
    click(&mut h, p);
    let app = h.state();
    assert_eq!(app.model.particles().len(), 2);
    assert_eq!(app.model.spring_count(), 0);
    assert_eq!(
        app.runner.system().positions()[1],
        x2,
        "the last particle moved down an index"
    );
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    h.step();
    assert_eq!(h.state().model.spring_count(), 2);
}

/// Save writes the scene in the format of `phasespace run`; loading it
/// gives back the same scene (particles, springs, fixed particle, motor,
/// plane, settings) and the same system.
#[test]
fn save_then_load_round_trip() {
    let mut h = harness(ViewerApp::empty());
    let c = view_center(&h);
    click(&mut h, c + egui::vec2(-150.0, -100.0));
    click(&mut h, c + egui::vec2(0.0, -100.0));
    click(&mut h, c + egui::vec2(150.0, -50.0));
    let (a, b) = (
        h.state().screen_of(0).unwrap(),
        h.state().screen_of(1).unwrap(),
    );
    drag(&mut h, a, b);
    ctrl_click(&mut h, a);
    h.state_mut().tool = Tool::Motor;
    let p2 = h.state().screen_of(2).unwrap();
    drag(&mut h, p2, p2 + egui::vec2(-40.0, 0.0));
    h.state_mut().tool = Tool::Plane;
    drag(
        &mut h,
        c + egui::vec2(-300.0, 200.0),
        c + egui::vec2(300.0, 200.0),
    );
    let dir = std::env::temp_dir().join(format!("phasespace-viewer-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("built.ron");
    h.state_mut().path = file.display().to_string();
    h.get_by_label("Save").click();
    h.step();
    h.step();
    assert!(file.exists(), "status: {:?}", h.state().status);
    let saved = h.state().model.clone();
    let text = std::fs::read_to_string(&file).unwrap();
    for kind in [
        "Particle(",
        "Spring(",
        "Fixed(",
        "Motor(",
        "Plane(",
        "Gravity(",
    ] {
        assert!(text.contains(kind), "{kind} missing in\n{text}");
    }
    // The file loads with the scene module (as `phasespace run` does) …
    let loaded = phasespace::scene::load(&file).expect("the saved file loads");
    assert_eq!(&loaded.scene.elements, &saved.scene().elements);
    // … and through the viewer's Load button, after clearing the scene.
    h.get_by_label("New").click();
    h.step();
    h.step();
    assert_eq!(h.state().model.particles().len(), 0);
    h.get_by_label("Load").click();
    h.step();
    h.step();
    let app = h.state();
    assert_eq!(app.model.scene(), saved.scene(), "status: {:?}", app.status);
    assert_eq!(app.model.particles()[0].control, Control::Fixed);
    assert!(matches!(
        app.model.particles()[2].control,
        Control::Circle { .. }
    ));
    assert_eq!(app.model.planes().len(), 1);
    let fresh = saved.build().unwrap();
    assert_eq!(app.runner.system().positions(), fresh.positions());
    assert_eq!(app.runner.system().planes(), fresh.planes());
    std::fs::remove_dir_all(&dir).ok();
}

/// A blow-up pauses the simulation and shows the runtime's message, and
/// the system keeps its last finite state.
#[test]
fn blow_up_pauses_with_message() {
    let mut app = ViewerApp::empty();
    app.set_integrator("euler").unwrap();
    app.set_dt(0.01).unwrap();
    app.settings.ks = 1e9;
    app.settings.kd = 0.0;
    let mut h = harness(app);
    let c = view_center(&h);
    click(&mut h, c + egui::vec2(-100.0, 0.0));
    click(&mut h, c + egui::vec2(100.0, 0.0));
    let (a, b) = (
        h.state().screen_of(0).unwrap(),
        h.state().screen_of(1).unwrap(),
    );
    drag(&mut h, a, b);
    assert_eq!(h.state().model.spring_count(), 1);
    // Hang the pair from the first particle: gravity stretches the spring.
    ctrl_click(&mut h, a);
    h.get_by_label("Run").click();
    // Explicit Euler with h·ω = 0.01·√(2·10⁹) ≈ 450 grows the error ~450×
    // per step: non-finite within a few hundred steps.
    for _ in 0..200 {
        h.step();
        if !h.state().runner.running {
            break;
        }
    }
    let app = h.state();
    assert!(
        !app.runner.running,
        "still running at t = {}",
        app.runner.system().time()
    );
    let err = app.runner.error().expect("an error is kept").to_string();
    h.step();
    // The label shows the runtime's own message (get_by_label panics if
    // there is no such label).
    h.get_by_label(&format!("Paused: {err}"));
    let sys = h.state().runner.system();
    assert!(sys
        .positions()
        .iter()
        .chain(sys.velocities())
        .all(|v| v.iter().all(|e| e.is_finite())));
    // Reset clears it and goes back to the start.
    h.get_by_label("Reset").click();
    h.step();
    h.step();
    assert!(h.state().runner.error().is_none());
    assert_eq!(h.state().runner.system().time(), 0.0);
}

/// The fixed step is decoupled from the frame rate: a frame of `Δ` takes
/// `⌊Δ/dt⌋` steps, never more than the cap, and a stall is not caught up.
#[test]
fn fixed_step_with_capped_substeps() {
    let mut app = still_scene();
    app.add_particle(Vec3::zeros()).unwrap();
    app.runner.run();
    app.runner.max_substeps = 10;
    app.set_dt(1e-3).unwrap();
    app.runner.advance(1.0 / 60.0);
    assert_eq!(app.runner.stats().substeps, 10, "capped at 10 (16 wanted)");
    assert!(app.runner.stats().behind);
    app.runner.max_substeps = 100;
    app.runner.advance(5.5e-3);
    assert_eq!(app.runner.stats().substeps, 5);
    app.runner.advance(10.0);
    assert_eq!(
        app.runner.stats().substeps,
        100,
        "a 10 s stall is not caught up"
    );
    let t = app.runner.system().time();
    assert!((t - 0.115).abs() < 1e-12, "t = {t}");
}

/// A quick click, press and release within one frame (as a real window
/// delivers a fast click, and as xdotool sends one), still adds a particle;
/// a quick Ctrl-click, with Ctrl released in the same frame, still fixes it.
#[test]
fn click_within_one_frame_counts() {
    let mut h = harness(still_scene());
    let p = view_center(&h);
    h.hover_at(p);
    h.step();
    let button = |pressed, modifiers| egui::Event::PointerButton {
        pos: p,
        button: PointerButton::Primary,
        pressed,
        modifiers,
    };
    h.input_mut().events.push(button(true, Modifiers::NONE));
    h.input_mut().events.push(button(false, Modifiers::NONE));
    h.step();
    assert_eq!(h.state().model.particles().len(), 1);
    let events = &mut h.input_mut().events;
    events.push(egui::Event::ModifiersChanged(Modifiers::COMMAND));
    events.push(button(true, Modifiers::COMMAND));
    events.push(button(false, Modifiers::COMMAND));
    events.push(egui::Event::ModifiersChanged(Modifiers::NONE));
    h.step();
    let app = h.state();
    assert_eq!(
        app.model.particles().len(),
        1,
        "the Ctrl-click added nothing"
    );
    assert_eq!(app.model.particles()[0].control, Control::Fixed);
}

/// The forces on the particles of `app`'s scene built afresh at `t = 0`.
fn scene_forces(app: &ViewerApp) -> Vec<Vec3> {
    let mut sys = app.model.build().expect("the scene builds");
    sys.compute_forces().expect("finite forces");
    sys.force_accumulators().to_vec()
}

/// The `on` list of the scene's `Pair` element, `None` when there is none.
fn pair_on(app: &ViewerApp) -> Option<Vec<usize>> {
    app.model.scene().elements.iter().find_map(|e| match e {
        phasespace::scene::Element::Pair { on, .. } => Some(on.clone()),
        _ => None,
    })
}

/// Deleting a particle renumbers a `Pair` restricted to a list of
/// particles, so that the interaction still acts among the same particles:
/// soft repulsion `U = k/2 (R − r)²` between the two listed ones,
/// `|f| = k (R − r)` along their line, and nothing on the unlisted one
/// lying within the cutoff of both. Deleting a listed particle drops it
/// from the list; the element goes when the list empties (an empty list
/// would mean every particle).
#[test]
fn delete_renumbers_pair_particle_list() {
    let dir = std::env::temp_dir().join(format!("viewer-pair-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("pair.ron");
    std::fs::write(
        &path,
        r#"Scene(name: "pair", duration: 1.0, integrator: (name: "symplectic-euler", dt: 0.001), elements: [
            Particle(mass: 1.0, x: (-0.5, 0.0, 0.0)),
            Particle(mass: 1.0, x: (0.0, 0.0, 0.0)),
            Particle(mass: 1.0, x: (0.03, 0.03, 0.0)),
            Particle(mass: 1.0, x: (0.06, 0.0, 0.0)),
            Pair(laws: [SoftRepulsion(stiffness: 20.0, radius: 0.1)], on: [1, 3]),
        ])"#,
    )
    .unwrap();
    let mut h = harness(ViewerApp::open(path.clone()).unwrap());
    h.step();
    // Delete particle 0 (far from the others) with the Delete tool.
    h.state_mut().tool = Tool::Delete;
    let p = h.state().screen_of(0).unwrap();
    click(&mut h, p);
    let app = h.state();
    assert_eq!(app.model.particles().len(), 3, "particle 0 deleted");
    assert_eq!(pair_on(app), Some(vec![0, 2]), "the pair's list renumbered");
    assert_eq!(app.runner.system().len(), 3);
    let f = scene_forces(app);
    let expected = 20.0 * (0.1 - 0.06);
    assert!(
        (f[0] - Vec3::new(-expected, 0.0, 0.0)).norm() < 1e-12,
        "f0 = {}",
        f[0]
    );
    assert!(
        (f[2] - Vec3::new(expected, 0.0, 0.0)).norm() < 1e-12,
        "f2 = {}",
        f[2]
    );
    assert_eq!(
        f[1],
        Vec3::zeros(),
        "the unlisted particle feels no pair force"
    );
    // Deleting a listed particle drops it from the list; the last one
    // takes the element with it.
    h.state_mut().delete_particle(0).unwrap();
    assert_eq!(pair_on(h.state()), Some(vec![1]));
    h.state_mut().delete_particle(1).unwrap();
    assert_eq!(pair_on(h.state()), None, "an emptied pair is removed");
    assert_eq!(h.state().model.particles().len(), 1);
    // Undo restores the list as it was.
    assert!(h.state_mut().undo());
    assert!(h.state_mut().undo());
    assert_eq!(pair_on(h.state()), Some(vec![0, 2]));
    std::fs::remove_dir_all(&dir).ok();
}

/// With a host's flat painter, a large scene (cloth-32: 5 826 springs)
/// goes to it as one batch a frame: every spring as a line between its
/// particles' screen positions, every free particle as a square (two
/// triangles) centred on its screen position, all opaque; the fixed
/// particles stay egui shapes.
#[test]
fn large_scene_goes_to_the_flat_painter() {
    use phasespace::viewer::draw::{FlatBatch, FlatPainter};
    use std::sync::{Arc, Mutex};
    let batches: Arc<Mutex<Vec<FlatBatch>>> = Arc::default();
    let sink = Arc::clone(&batches);
    let painter: FlatPainter = Arc::new(move |_painter: &egui::Painter, batch: FlatBatch| {
        sink.lock().unwrap().push(batch);
    });
    let model = phasespace::viewer::Model::cloth(32).unwrap();
    let mut app = ViewerApp::new(model, None).unwrap();
    app.set_flat_painter(Some(painter));
    let mut h = harness(app);
    h.step();
    let batches = std::mem::take(&mut *batches.lock().unwrap());
    assert!(!batches.is_empty(), "a frame hands the painter a batch");
    let batch = batches.last().unwrap();
    let app = h.state();
    let springs: Vec<_> = app.model.springs().collect();
    assert_eq!(springs.len(), 5826);
    assert_eq!(
        batch.lines.len(),
        2 * springs.len(),
        "two vertices a spring"
    );
    let near = |v: [f32; 2], p: Pos2| (v[0] - p.x).abs() < 1e-3 && (v[1] - p.y).abs() < 1e-3;
    for (k, s) in springs.iter().enumerate() {
        let (a, b) = (app.screen_of(s.a).unwrap(), app.screen_of(s.b).unwrap());
        assert!(
            near(batch.lines[2 * k].pos, a) && near(batch.lines[2 * k + 1].pos, b),
            "spring {k} drawn between its particles"
        );
    }
    let free: Vec<usize> = (0..app.model.particles().len())
        .filter(|&i| app.model.particles()[i].control == Control::Free)
        .collect();
    assert!(free.len() < 1024, "the cloth has fixed particles");
    assert_eq!(
        batch.triangles.len(),
        6 * free.len(),
        "two triangles a free particle"
    );
    for (k, &i) in free.iter().enumerate() {
        let quad = &batch.triangles[6 * k..6 * k + 6];
        let (sx, sy) = quad
            .iter()
            .fold((0.0, 0.0), |(x, y), v| (x + v.pos[0], y + v.pos[1]));
        let centre = Pos2::new(sx / 6.0, sy / 6.0);
        let p = app.screen_of(i).unwrap();
        assert!(
            centre.distance(p) < 1e-3,
            "particle {i}'s square centred on it"
        );
    }
    assert!(
        batch
            .lines
            .iter()
            .chain(&batch.triangles)
            .all(|v| v.color[3] == 255),
        "opaque"
    );
}

// ----- work is safe: save, shortcuts, undoable scene changes ---------------

/// A fresh directory under the system's temp dir for one test.
fn temp_dir(tag: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("phasespace-viewer-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Ctrl+S on a scene that has no file yet saves it under a default name
/// (`<scene name>.ron` in the viewer's default directory) instead of
/// failing on an empty path; the file loads back with what was built. The
/// same after "Cloth 32" (`cloth-32.ron`), and a second save of another
/// empty-path scene does not overwrite the first (`viewer-2.ron`).
#[test]
fn save_from_empty_scene_uses_a_default_name() {
    let dir = temp_dir("save-empty");
    let mut app = ViewerApp::empty();
    app.default_dir = dir.clone();
    let mut h = harness(app);
    let c = view_center(&h);
    click(&mut h, c + egui::vec2(-100.0, 0.0));
    click(&mut h, c + egui::vec2(100.0, 0.0));
    h.key_press_modifiers(Modifiers::COMMAND, Key::S);
    h.step();
    let file = dir.join("viewer.ron");
    assert!(file.exists(), "status: {:?}", h.state().status);
    let loaded = phasespace::scene::load(&file).expect("the saved file loads");
    assert_eq!(&loaded.scene.elements, &h.state().model.scene().elements);
    assert_eq!(
        h.state().path,
        file.display().to_string(),
        "the field shows the file"
    );
    assert!(h.state().status.as_deref().unwrap().starts_with("saved"));

    let mut app = ViewerApp::empty();
    app.default_dir = dir.clone();
    let mut h = harness(app);
    h.get_by_label("Cloth 32").click();
    h.step();
    h.step();
    h.key_press_modifiers(Modifiers::COMMAND, Key::S);
    h.step();
    let cloth = dir.join("cloth-32.ron");
    assert!(cloth.exists(), "status: {:?}", h.state().status);
    let loaded = phasespace::scene::load(&cloth).unwrap();
    assert_eq!(
        loaded.scene.elements.len(),
        h.state().model.scene().elements.len()
    );

    let mut app = ViewerApp::empty();
    app.default_dir = dir.clone();
    let mut h = harness(app);
    let c = view_center(&h);
    click(&mut h, c);
    h.key_press_modifiers(Modifiers::COMMAND, Key::S);
    h.step();
    assert!(
        dir.join("viewer-2.ron").exists(),
        "status: {:?}",
        h.state().status
    );
    let first = phasespace::scene::load(&file).unwrap();
    assert_eq!(
        first
            .scene
            .elements
            .iter()
            .filter(|e| matches!(e, phasespace::scene::Element::Particle { .. }))
            .count(),
        2,
        "the first file was not overwritten"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Ctrl+S works while a text field has focus (here the file field, just
/// typed into); plain keys typed into the field stay text (a space does
/// not start the simulation).
#[test]
fn ctrl_s_saves_while_a_text_field_has_focus() {
    let dir = temp_dir("save-focus");
    let file = dir.join("typed name.ron");
    let mut h = harness(still_scene());
    let c = view_center(&h);
    click(&mut h, c);
    h.get_by_label("Scene file").click();
    h.step();
    h.get_by_label("Scene file")
        .type_text(&file.display().to_string());
    h.step();
    assert!(h.ctx.egui_wants_keyboard_input(), "the field has focus");
    assert!(
        !h.state().runner.running,
        "the space typed is text, not Run"
    );
    assert_eq!(h.state().path, file.display().to_string());
    h.key_press_modifiers(Modifiers::COMMAND, Key::S);
    h.step();
    assert!(file.exists(), "status: {:?}", h.state().status);
    std::fs::remove_dir_all(&dir).ok();
}

/// New, Cloth 32, Load and the scene picker replace the scene as edits:
/// Ctrl+Z brings the previous scene back, with its live state, and Ctrl+Y
/// goes forward again.
#[test]
fn new_load_and_cloth_are_undoable() {
    let dir = temp_dir("undo-replace");
    let mut h = harness(still_scene());
    let c = view_center(&h);
    click(&mut h, c + egui::vec2(-100.0, 0.0));
    click(&mut h, c + egui::vec2(100.0, 0.0));
    let built = h.state().model.clone();
    let x = h.state().runner.system().positions().to_vec();
    h.get_by_label("New").click();
    h.step();
    h.step();
    assert_eq!(h.state().model.particles().len(), 0);
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    h.step();
    assert_eq!(h.state().model, built, "undo of New");
    assert_eq!(h.state().runner.system().positions(), &x[..]);
    h.get_by_label("Cloth 32").click();
    h.step();
    h.step();
    assert_eq!(h.state().model.particles().len(), 1024);
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    h.step();
    assert_eq!(h.state().model, built, "undo of Cloth 32");
    assert_eq!(h.state().runner.dt(), built.integrator().dt, "its step too");
    h.key_press_modifiers(Modifiers::COMMAND, Key::Y);
    h.step();
    assert_eq!(h.state().model.particles().len(), 1024, "redo of Cloth 32");
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    h.step();
    // Load a file over the built scene, then undo it.
    let file = dir.join("one.ron");
    let mut one = phasespace::viewer::Model::new();
    one.add_particle(2.0, Vec3::new(0.0, 1.0, 0.0));
    one.save(&file).unwrap();
    h.state_mut().path = file.display().to_string();
    h.get_by_label("Load").click();
    h.step();
    h.step();
    assert_eq!(h.state().model.particles().len(), 1);
    assert_eq!(h.state().model.particles()[0].mass, 2.0);
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    h.step();
    assert_eq!(h.state().model, built, "undo of Load");
    std::fs::remove_dir_all(&dir).ok();
}

/// Typing a value into a slider's field and pressing Enter is one edit,
/// applied once: the live springs get only the final value (no
/// intermediate 1, 12, 123 …), one Ctrl+Z goes back to the value before,
/// and the slider then shows that value.
#[test]
fn typing_a_value_is_one_edit() {
    let mut h = harness(still_scene());
    let c = view_center(&h);
    click(&mut h, c + egui::vec2(-100.0, 0.0));
    click(&mut h, c + egui::vec2(100.0, 0.0));
    let (a, b) = (
        h.state().screen_of(0).unwrap(),
        h.state().screen_of(1).unwrap(),
    );
    drag(&mut h, a, b);
    let before = h.state().model.springs().next().unwrap().ks;
    let edits = h.state().history.len();
    let field = ks_field(&h);
    field.click();
    h.step();
    let mut applied = Vec::new();
    for ch in "12345".chars() {
        ks_field(&h).type_text(&ch.to_string());
        h.step();
        applied.push(h.state().model.springs().next().unwrap().ks);
    }
    assert!(
        applied.iter().all(|&k| k == before),
        "values applied while typing: {applied:?}"
    );
    h.key_press(Key::Enter);
    h.step();
    h.step();
    let app = h.state();
    assert_eq!(app.model.springs().next().unwrap().ks, 12345.0);
    assert_eq!(app.history.len(), edits + 1, "one edit");
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    h.step();
    h.step();
    let app = h.state();
    assert_eq!(
        app.model.springs().next().unwrap().ks,
        before,
        "one undo goes back"
    );
    assert_eq!(app.settings.ks, before, "the slider shows the value again");
    h.get_by_value(&format!("{before}"));
}

/// The value field of the "spring ks" slider.
fn ks_field<'a>(h: &'a Harness<'_, ViewerApp>) -> egui_kittest::Node<'a> {
    let ks = h.state().settings.ks;
    h.get_all_by_role(egui::accesskit::Role::SpinButton)
        .find(|n| n.value().is_some_and(|v| v.parse::<f64>().ok() == Some(ks)) || n.is_focused())
        .expect("the ks field")
}

/// The energy history never runs back in time: after an undo to an
/// earlier state and more running, its times still increase; and the
/// plot's bounds hold every sample.
#[test]
fn energy_history_stays_ordered_after_undo() {
    let mut h = harness(ViewerApp::empty());
    let c = view_center(&h);
    click(&mut h, c);
    h.key_press(Key::Space);
    h.run_steps(20);
    click(&mut h, c + egui::vec2(100.0, 0.0));
    h.run_steps(20);
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    h.run_steps(20);
    h.key_press_modifiers(Modifiers::COMMAND, Key::Y);
    h.run_steps(10);
    let app = h.state();
    let t: Vec<f64> = app.runner.history().iter().map(|s| s.t).collect();
    assert!(t.len() > 20);
    assert!(
        t.windows(2).all(|w| w[1] > w[0]),
        "history times not increasing: {t:?}"
    );
    assert!(*t.last().unwrap() <= app.runner.system().time());
    let [[t0, lo], [t1, hi]] = phasespace::viewer::panel::energy_bounds(app.runner.history());
    for s in app.runner.history() {
        assert!(s.t >= t0 && s.t <= t1);
        for e in [s.kinetic, s.potential, s.total()] {
            assert!(e > lo && e < hi, "{e} outside {lo}..{hi}");
        }
    }
}

/// The issue's blow-up (dt 0.05 s, springs of 10⁵ N/m on 1 kg, semi-
/// implicit Euler: h ω ≈ 16, far past its limit of 2) pauses within a
/// few steps, not at t = 14 s; the state kept is from before the jump
/// (finite, the particles within a metre of where they were); the message
/// carries no float noise; undo clears the error.
#[test]
fn blow_up_is_caught_early_and_undo_clears_it() {
    let mut h = harness(ViewerApp::empty());
    let c = view_center(&h);
    click(&mut h, c + egui::vec2(-100.0, 0.0));
    click(&mut h, c + egui::vec2(100.0, 0.0));
    let (a, b) = (
        h.state().screen_of(0).unwrap(),
        h.state().screen_of(1).unwrap(),
    );
    drag(&mut h, a, b);
    ctrl_click(&mut h, a);
    h.state_mut().set_dt(0.05).unwrap();
    let kd = h.state().settings.kd;
    h.state_mut().set_spring_constants(1e5, kd).unwrap();
    let start = h.state().runner.system().positions().to_vec();
    h.key_press(Key::Space);
    for _ in 0..200 {
        h.step();
        if !h.state().runner.running {
            break;
        }
    }
    let app = h.state();
    assert!(
        !app.runner.running,
        "still running at t = {}",
        app.runner.system().time()
    );
    let err = app.runner.error().expect("a blow-up error").clone();
    let phasespace::viewer::ViewerError::BlowUp { time, .. } = err else {
        panic!("not a blow-up: {err}");
    };
    assert!(time <= 0.5, "caught at t = {time}");
    let x = app.runner.system().positions();
    for (p, q) in x.iter().zip(&start) {
        assert!(
            (p - q).norm() < 1.0,
            "kept state {p} far from the start {q}"
        );
    }
    let msg = err.to_string();
    assert!(
        !msg.contains("00000") && !msg.contains("99999"),
        "float noise in {msg}"
    );
    h.step();
    h.get_by_label(&format!("Paused: {msg}"));
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    h.step();
    assert!(h.state().runner.error().is_none(), "undo clears the error");
    assert!(h.query_by_label(&format!("Paused: {msg}")).is_none());
    assert!(!h.state().runner.history().is_empty(), "the plot has data");
}

/// The guard also catches a slow blow-up (explicit Euler on an undamped
/// spring gains a factor `1 + h²ω²` of energy a step, here 3 %: too slow
/// for the sliding window) against the energy at the start of the run,
/// long before the state overflows, and hands back a state below the
/// bound that tripped.
#[test]
fn slow_blow_up_is_caught_before_overflow() {
    let mut app = still_scene();
    app.set_integrator("euler").unwrap();
    app.set_dt(1e-3).unwrap();
    let a = app.add_particle(Vec3::zeros()).unwrap();
    let b = app.add_particle(Vec3::new(1.0, 0.0, 0.0)).unwrap();
    app.settings.ks = 3e4; // ω ≈ 173 rad/s, h ω ≈ 0.17
    app.settings.kd = 0.0;
    app.add_spring(a, b).unwrap();
    app.toggle_fixed(a).unwrap();
    // Start stretched by 1 cm: A = ½ ks 0.01² = 1.5 J.
    let mut stretched = app.model.springs().next().copied().unwrap();
    stretched.rest = 0.99;
    app.edit("stretch", |m| {
        m.remove_spring(0);
        m.add_spring(stretched);
        (0..2).map(Some).collect()
    })
    .unwrap();
    app.runner.run();
    let mut frames = 0;
    while app.runner.running && frames < 2000 {
        app.runner.advance(1.0 / 60.0);
        frames += 1;
    }
    let err = app.runner.error().expect("caught").clone();
    let phasespace::viewer::ViewerError::BlowUp { time, .. } = err else {
        panic!("not a blow-up: {err}");
    };
    // 1.5 J · 1.03ⁿ reaches 10³ (1.5 + 21.6) J after ~ 320 steps.
    assert!(time < 0.6, "caught at t = {time} ({err})");
    let e = app.runner.system().energy();
    let kept = e.kinetic + e.elastic;
    assert!(
        kept.is_finite() && kept < 1e3 * (1.5 + 21.6),
        "kept state's energy {kept} J ({err})"
    );
}

// ----- gestures ----------------------------------------------------------

/// A build-drag from a particle released outside the scene view (over
/// the panel, or outside the window) is cancelled: no particle, no spring.
#[test]
fn drag_released_outside_the_view_is_cancelled() {
    let mut h = harness(still_scene());
    let c = view_center(&h);
    click(&mut h, c);
    let p = h.state().screen_of(0).unwrap();
    let rect = h.state().view_rect().unwrap();
    for outside in [
        Pos2::new(rect.left() - 40.0, p.y),
        Pos2::new(p.x, rect.bottom() + 60.0),
    ] {
        press(&mut h, p, PointerButton::Primary, Modifiers::NONE);
        move_to(&mut h, p, outside, 8);
        release(&mut h, outside, PointerButton::Primary, Modifiers::NONE);
        h.run_steps(2);
        let app = h.state();
        assert_eq!(app.model.particles().len(), 1, "released at {outside:?}");
        assert_eq!(app.model.spring_count(), 0);
    }
    // The same drag released inside still builds.
    press(&mut h, p, PointerButton::Primary, Modifiers::NONE);
    move_to(&mut h, p, p + egui::vec2(120.0, 0.0), 8);
    release(
        &mut h,
        p + egui::vec2(120.0, 0.0),
        PointerButton::Primary,
        Modifiers::NONE,
    );
    assert_eq!(h.state().model.particles().len(), 2);
    assert_eq!(h.state().model.spring_count(), 1);
}

/// Grabbing scales to what it moves: a right-drag of cloth-32's free
/// bottom corner (particles of ~1 g held by springs of 500 N/m) moves the
/// corner by at least half the drag distance toward the cursor within
/// 1 s of simulated time, through forces alone (after one frame it has
/// gone only part of the way), without overshooting far past the cursor
/// (critical damping), and without a blow-up.
#[test]
fn grab_moves_cloth_corner() {
    let model = phasespace::viewer::Model::cloth(32).unwrap();
    let mut h = harness(ViewerApp::new(model, None).unwrap());
    h.step();
    let corner = 31 * 32;
    let start = h.state().runner.system().positions()[corner];
    let p0 = h.state().screen_of(corner).unwrap();
    press(&mut h, p0, PointerButton::Secondary, Modifiers::NONE);
    assert!(h.state().runner.grabbed().is_some(), "right-press grabs");
    let to = p0 + egui::vec2(-120.0, 60.0);
    move_to(&mut h, p0, to, 4);
    h.run_steps(10);
    let target = h.state().runner.grabbed().unwrap().target;
    let d = target - start;
    let dist = d.norm();
    assert!(dist > 0.2, "drag of {dist} m");
    let dir = d / dist;
    // One step ('.') from rest moves the corner by h² ks d / m, a fraction
    // of the way: a spring pulls, the particle is not put at the cursor.
    h.key_press(Key::Period);
    h.step();
    let one = (h.state().runner.system().positions()[corner] - start).dot(&dir);
    assert!(
        one > 0.0 && one < 0.5 * dist,
        "one step moved {one} of {dist} m"
    );
    h.key_press(Key::Space);
    let t0 = h.state().runner.system().time();
    let mut first = None;
    let mut best: f64 = 0.0;
    let mut worst_over: f64 = 0.0;
    while h.state().runner.system().time() < t0 + 1.0 {
        h.step();
        let app = h.state();
        assert!(app.runner.error().is_none(), "{:?}", app.runner.error());
        let along = (app.runner.system().positions()[corner] - start).dot(&dir);
        first.get_or_insert(along);
        best = best.max(along);
        worst_over = worst_over.max(along - dist);
    }
    let first = first.unwrap();
    eprintln!("cloth grab: drag {dist:.3} m, one step {one:.4} m, first frame {first:.3} m, best {best:.3} m, overshoot {worst_over:.4} m");
    assert!(
        best >= 0.5 * dist,
        "the corner followed {best} of {dist} m in 1 s"
    );
    assert!(worst_over < 0.25 * dist, "overshoot {worst_over} m");
    release(&mut h, to, PointerButton::Secondary, Modifiers::NONE);
    assert!(h.state().runner.grabbed().is_none());
}

// ----- discoverability ------------------------------------------------------

/// F1 and `?` open a help overlay that lists every tool's help line and
/// every shortcut; Esc closes it.
#[test]
fn help_overlay_lists_tools_and_shortcuts() {
    let mut h = harness(still_scene());
    assert!(!h.state().show_help);
    assert!(
        h.query_by_label(Tool::Delete.help()).is_none(),
        "closed at start"
    );
    h.key_press(Key::F1);
    h.step();
    assert!(h.state().show_help);
    for t in Tool::ALL {
        assert!(h.query_all_by_label(t.help()).count() >= 1, "{}", t.label());
    }
    for (k, _) in phasespace::viewer::panel::SHORTCUTS {
        h.get_by_label(k);
    }
    h.key_press(Key::Escape);
    h.step();
    assert!(!h.state().show_help);
    h.key_press(Key::Questionmark);
    h.step();
    assert!(h.state().show_help, "? opens it too");
}

/// The inspector shows the particle under the cursor (its mass and
/// position) and a clicked spring's rest length and current length.
#[test]
fn inspector_shows_hovered_particle() {
    let mut app = still_scene();
    app.settings.mass = 0.25;
    let mut h = harness(app);
    let c = view_center(&h);
    click(&mut h, c);
    h.hover_at(c + egui::vec2(300.0, 200.0));
    h.step();
    h.hover_at(c);
    h.step();
    h.step();
    h.get_by_label("mass 0.25 kg");
    h.get_by_label_contains("Under the cursor: particle 0");
}

/// Example scenes open with their motion in view: the camera is fitted to
/// where the scene goes in its first seconds, so in bouncing_box every
/// particle stays inside the view for its first 2 s.
#[test]
fn example_scene_motion_stays_in_view() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes/bouncing_box.ron");
    let mut h = harness(ViewerApp::open(path).unwrap());
    h.step();
    h.key_press(Key::Space);
    let mut frames = 0;
    while h.state().runner.system().time() < 2.0 && frames < 400 {
        h.step();
        frames += 1;
        let app = h.state();
        let rect = app.view_rect().unwrap();
        for i in 0..app.runner.system().len() {
            let p = app.screen_of(i).unwrap();
            assert!(
                rect.contains(p),
                "particle {i} at {p:?} left the view at t = {}",
                app.runner.system().time()
            );
        }
    }
}

/// The scene picker lists `examples/scenes` and opens the one chosen
/// (undoable like Load).
#[test]
fn scene_picker_opens_an_example() {
    let mut h = harness(still_scene());
    assert!(
        h.state()
            .example_scenes
            .iter()
            .any(|p| p.ends_with("bouncing_box.ron")),
        "{:?}",
        h.state().example_scenes
    );
    h.get_by_role_and_label(egui::accesskit::Role::ComboBox, "Example scenes")
        .click();
    h.step();
    h.step();
    h.get_by_label("bouncing_box").click();
    h.step();
    h.step();
    let app = h.state();
    assert_eq!(
        app.model.scene().name,
        "bouncing_box",
        "status {:?}",
        app.status
    );
    assert_eq!(app.model.particles().len(), 8);
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    h.step();
    assert_eq!(h.state().model.particles().len(), 0, "undo goes back");
}

/// The live readouts are the quantities they name: `max |C|` is the
/// largest `||a − b| − r|` over the springs at the live positions, the
/// energy drift is `E(now) − E(at Run)`, and a clicked spring's inspector
/// shows its rest length and current length.
#[test]
fn readouts_show_max_c_and_energy_drift() {
    use phasespace::viewer::format::quantity;
    let mut h = harness(ViewerApp::empty());
    let c = view_center(&h);
    click(&mut h, c + egui::vec2(-100.0, 0.0));
    click(&mut h, c + egui::vec2(100.0, 0.0));
    let (a, b) = (
        h.state().screen_of(0).unwrap(),
        h.state().screen_of(1).unwrap(),
    );
    drag(&mut h, a, b);
    ctrl_click(&mut h, a);
    let e0 = h.state().runner.system().energy().total();
    h.key_press(Key::Space);
    h.run_steps(15);
    h.key_press(Key::Space);
    h.step();
    let app = h.state();
    assert!(!app.runner.running);
    let x = app.runner.system().positions();
    let s = *app.model.springs().next().unwrap();
    let l = (x[s.a] - x[s.b]).norm();
    let c_now = (l - s.rest).abs();
    assert!(c_now > 1e-4, "the spring stretched: {c_now}");
    h.get_by_label(&format!(
        "max |C| over springs (|l| − r): {}",
        quantity(c_now, "m")
    ));
    let drift = app.runner.system().energy().total() - e0;
    h.get_by_label(&format!(
        "energy drift E − E₀ since Run: {}",
        quantity(drift, "J")
    ));
    // Click the spring's middle (Build tool on a spring adds a particle,
    // so inspect with the Fix tool, which leaves springs alone).
    h.state_mut().tool = Tool::Fix;
    let (pa, pb) = (
        h.state().screen_of(0).unwrap(),
        h.state().screen_of(1).unwrap(),
    );
    let mid = pa + (pb - pa) * 0.5;
    click(&mut h, mid);
    h.hover_at(mid);
    h.step();
    h.get_by_label_contains("spring 0 (0 – 1)");
    h.get_by_label(&format!(
        "rest {} · length {} · C {}",
        quantity(s.rest, "m"),
        quantity(l, "m"),
        quantity(l - s.rest, "m")
    ));
}
