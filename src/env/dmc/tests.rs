//! Tests of the suite tasks against closed forms of their geometry (hand-worked from the
//! model files) and of the settling wrapper. Agreement with dm_control itself is in
//! `tests/dmc_agreement.rs`.

use std::f64::consts::PI;

use super::tasks::{Acrobot, BallInCup, DmcEnv, Hopper, Pendulum, Task};
use super::*;
use super::{Settle, SettleStats};
use crate::env::{make_env, Env, EnvError};

fn load<T: Task>() -> DmcEnv<T> {
    DmcEnv::<T>::load(&mujoco_dir().join("suite"))
        .unwrap_or_else(|e| panic!("{e} (run scripts/setup-mujoco)"))
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn specs_match_the_suite() {
    let expect = [
        ("pendulum", 3, 1, 2),
        ("acrobot", 6, 1, 4),
        ("ball_in_cup", 8, 2, 8),
        ("hopper", 15, 4, 14),
    ];
    for (name, obs, act, state) in expect {
        let mut e = task(name).unwrap();
        let s = e.spec().clone();
        assert_eq!(s.name, name);
        assert_eq!(s.obs_dim, obs, "{name}");
        assert_eq!(s.act_dim, act, "{name}");
        assert_eq!(s.action_low, vec![-1.0; act], "{name}");
        assert_eq!(s.action_high, vec![1.0; act], "{name}");
        assert_eq!(s.state_names.len(), state, "{name}");
        assert_eq!(s.max_episode_steps, 1000);
        assert!(!s.goal_directed && s.obs_low.is_none() && s.obs_high.is_none());
        assert_eq!(e.reset(Some(3)).len(), obs);
        assert_eq!(e.step(&vec![0.0; act]).obs.len(), obs);
    }
    let h = task("hopper").unwrap();
    assert_eq!(h.spec().state_names[0], "qpos.rootx");
    assert_eq!(h.spec().state_names[7], "qvel.rootx");
    assert!(matches!(
        task("cartpole"),
        Err(EnvError::UnknownTask { .. })
    ));
}

#[test]
fn control_steps_take_dm_controls_sub_steps() {
    assert_eq!(load::<Pendulum>().n_sub_steps(), 1);
    assert_eq!(load::<Acrobot>().n_sub_steps(), 1);
    assert_eq!(load::<BallInCup>().n_sub_steps(), 10);
    assert_eq!(load::<Hopper>().n_sub_steps(), 4);
    // Simulated time per control step: 0.02, 0.01, 0.02, 0.02 s.
    for (name, dt) in [
        ("pendulum", 0.02),
        ("acrobot", 0.01),
        ("ball_in_cup", 0.02),
        ("hopper", 0.02),
    ] {
        let mut e = load_any(name);
        e.reset(Some(1));
        let act = vec![0.0; e.spec().act_dim];
        for _ in 0..10 {
            e.step(&act);
        }
        let t = e.time();
        assert!(close(t, 10.0 * dt, 1e-12), "{name}: time {t}");
    }
}

/// The concrete env behind a name, with access to simulated time.
trait Timed: Env {
    fn time(&self) -> f64;
}
impl<T: Task> Timed for DmcEnv<T> {
    fn time(&self) -> f64 {
        self.parts().1.ffi().time
    }
}
fn load_any(name: &str) -> Box<dyn Timed> {
    match name {
        "pendulum" => Box::new(load::<Pendulum>()),
        "acrobot" => Box::new(load::<Acrobot>()),
        "ball_in_cup" => Box::new(load::<BallInCup>()),
        _ => Box::new(load::<Hopper>()),
    }
}

#[test]
fn pendulum_observation_and_reward_follow_the_hinge_angle() {
    // The hinge turns about y: the pole's z-axis is (sin q, 0, cos q), so the observation
    // at rest is (cos q, sin q, qdot) and the reward needs q within 8 degrees of 0.
    let mut e = load::<Pendulum>();
    for q in [0.0, 0.3, -2.0, 3.0] {
        let o = e.set_state(&[q, 0.25]).unwrap();
        assert!(
            close(o[0], q.cos(), 1e-12) && close(o[1], q.sin(), 1e-12),
            "{o:?}"
        );
        assert_eq!(o[2], 0.25);
    }
    e.set_state(&[0.0, 0.0]).unwrap();
    assert_eq!(e.step(&[0.0]).reward, 1.0);
    e.set_state(&[7.5f64.to_radians(), 0.0]).unwrap();
    assert_eq!(e.step(&[0.0]).reward, 1.0, "7.5 degrees, falling slowly");
    e.set_state(&[8.5f64.to_radians(), 0.0]).unwrap();
    assert_eq!(e.step(&[0.0]).reward, 0.0);
    e.set_state(&[PI, 0.0]).unwrap();
    assert_eq!(e.step(&[1.0]).reward, 0.0);
}

/// Tip of the acrobot from its observation: shoulder at (0, 2), two unit links.
fn acrobot_tip(o: &[f64]) -> (f64, f64) {
    (o[0] + o[1], 2.0 + o[2] + o[3])
}

#[test]
fn acrobot_observation_and_reward_follow_the_link_angles() {
    let mut e = load::<Acrobot>();
    for (q1, q2) in [(0.0, 0.0), (0.4, -1.0), (3.0, 2.0)] {
        let o = e.set_state(&[q1, q2, 0.5, -0.5]).unwrap();
        let expect = [
            q1.sin(),
            (q1 + q2).sin(),
            q1.cos(),
            (q1 + q2).cos(),
            0.5,
            -0.5,
        ];
        for (a, b) in o.iter().zip(expect) {
            assert!(close(*a, b, 1e-12), "{o:?} vs {expect:?}");
        }
        let (x, z) = acrobot_tip(&o);
        let dist = (x * x + (z - 4.0).powi(2)).sqrt();
        let (task, data) = e.parts();
        assert!(close(task.to_target(data), dist, 1e-12));
    }
    // Upright: the tip is on the target. Shoulder at 0.09 rad with the elbow straight puts
    // the tip 2 * 2 sin(0.045) = 0.180 from the target (inside 0.2); 0.11 rad gives 0.220.
    e.set_state(&[0.0, 0.0, 0.0, 0.0]).unwrap();
    assert_eq!(e.step(&[0.0]).reward, 1.0);
    e.set_state(&[0.09, 0.0, 0.0, 0.0]).unwrap();
    assert_eq!(e.step(&[0.0]).reward, 1.0);
    e.set_state(&[0.11, 0.0, 0.0, 0.0]).unwrap();
    assert_eq!(e.step(&[0.0]).reward, 0.0);
}

#[test]
fn ball_in_cup_reward_needs_the_ball_inside_the_target_box() {
    // Cup at (cup_x, 0.6 + cup_z), target box centre 0.05 below it, half-size 0.05;
    // ball at (ball_x, 0.2 + ball_z), radius 0.025. Ball centred in the box: 1.
    let mut e = load::<BallInCup>();
    let o = e
        .set_state(&[0.0, 0.0, 0.0, 0.35, 0.0, 0.0, 0.0, 0.0])
        .unwrap();
    assert_eq!(o, vec![0.0, 0.0, 0.0, 0.35, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(e.step(&[0.0, 0.0]).reward, 1.0);
    // 0.03 to the side of the centre: |dx| = 0.03 > 0.025.
    e.set_state(&[0.1, 0.0, 0.13, 0.35, 0.0, 0.0, 0.0, 0.0])
        .unwrap();
    assert_eq!(e.step(&[0.0, 0.0]).reward, 0.0);
    // Hanging below the cup.
    e.set_state(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        .unwrap();
    assert_eq!(e.step(&[0.0, 0.0]).reward, 0.0);
}

#[test]
fn hopper_reward_is_standing_times_small_control() {
    // Upright with the knee at its 5 degree limit: torso centre of mass about 1.07,
    // foot's about 0.10, height ~0.97 inside (0.6, 2); not touching the floor.
    let mut e = load::<Hopper>();
    let mut s = vec![0.0; 14];
    s[5] = 5f64.to_radians();
    let o = e.set_state(&s).unwrap();
    assert_eq!(&o[..6], &s[1..7]);
    assert_eq!(&o[13..], &[0.0, 0.0], "no contact, touch sensors 0");
    let (task, data) = e.parts();
    let h = task.height(data);
    assert!(h > 0.9 && h < 1.05, "height {h}");
    assert!(close(e.step(&[0.0; 4]).reward, 1.0, 1e-12));
    e.set_state(&s).unwrap();
    // small_control = mean(1 - 0.25, 1 - 0.25, 1, 0) = 0.625 -> (0.625 + 4) / 5.
    let r = e.step(&[0.5, -0.5, 0.0, 3.0]).reward;
    assert!(close(r, 0.925, 1e-12), "{r}");
    // Lying on the floor: torso at height 0.1, rotated 90 degrees.
    s[1] = -0.9;
    s[2] = PI / 2.0;
    e.set_state(&s).unwrap();
    assert_eq!(e.step(&[0.0; 4]).reward, 0.0);
}

#[test]
fn set_state_validates_length_and_finiteness() {
    let mut e = task("ball_in_cup").unwrap();
    let err = e.set_state(&[0.0; 7]).unwrap_err().to_string();
    assert!(
        err.contains("expected 8") && err.contains("qpos.cup_x"),
        "{err}"
    );
    let mut s = [0.0; 8];
    s[6] = f64::NAN;
    let err = e.set_state(&s).unwrap_err().to_string();
    assert!(
        err.contains("qvel.ball_x") && err.contains("finite"),
        "{err}"
    );
    assert!(e.set_state(&[0.0; 8]).is_ok());
}

#[test]
fn resets_follow_the_seed_and_the_initial_distributions() {
    for name in TASK_NAMES {
        let mut e = task(name).unwrap();
        let a = e.reset(Some(11));
        let b = e.reset(Some(11));
        let c = e.reset(None);
        assert_eq!(a, b, "{name}");
        assert_ne!(a, c, "{name}");
    }
    // Pendulum: the angle is uniform on (-pi, pi): both halves are drawn.
    let mut e = load::<Pendulum>();
    let (mut up, mut n) = (0u64, 400u64);
    for s in 0..n {
        let o = e.reset(Some(s));
        assert_eq!(o[2], 0.0);
        up += u64::from(o[0] > 0.0);
    }
    n /= 2;
    assert!(up > n - 40 && up < n + 40, "{up} of {}", 2 * n);
    // Ball in cup: ball x in (-0.2, 0.2), z in (0.2, 0.5), cup at rest at 0.
    let mut e = load::<BallInCup>();
    for s in 0..200 {
        let o = e.reset(Some(s));
        assert!(o[2].abs() < 0.2 && o[3] > 0.2 && o[3] < 0.5, "{o:?}");
        assert_eq!(&o[..2], &[0.0, 0.0]);
        assert_eq!(e.parts().1.ffi().ncon, 0, "no contact at the start");
    }
    // Hopper: rootx, rootz unchanged; joints inside their ranges (degrees in the XML).
    let mut e = load::<Hopper>();
    let ranges = [(-30.0, 30.0), (-170.0, 10.0), (5.0, 150.0), (-45.0, 45.0)];
    for s in 0..200 {
        let o = e.reset(Some(s));
        assert_eq!(o[0], 0.0, "rootz");
        assert!(o[1].abs() <= PI);
        for (q, (lo, hi)) in o[2..6].iter().zip(ranges) {
            let (lo, hi): (f64, f64) = (lo, hi);
            assert!(*q >= lo.to_radians() && *q <= hi.to_radians(), "{o:?}");
        }
    }
}

#[test]
fn make_env_applies_settling_frame_skip_and_time_limit() {
    let opts = TaskOptions {
        max_episode_steps: 5,
        frame_skip: 2,
        settle_steps: 0,
    };
    let mut e = make_env("acrobot", &opts).unwrap();
    let mut raw = task("acrobot").unwrap();
    let o = e.reset(Some(4));
    assert_eq!(o, raw.reset(Some(4)), "no settling with settle_steps = 0");
    for t in 0..5 {
        let r = e.step(&[0.3]);
        raw.step(&[0.3]);
        let r2 = raw.step(&[0.3]);
        assert_eq!(r.obs, r2.obs, "two base steps per agent step");
        assert_eq!(r.truncated, t == 4);
    }
}

/// Settles `RESETS` seeded episodes of task `T`; checks that each starts with zero
/// reward (one more zero-action step also rewards nothing) and that `far` holds for the
/// observation and task quantities; returns the wrapper's statistics.
fn check_settling<T: Task>(
    far: impl Fn(&[f64], &T, &super::physics::Data) -> Result<(), String>,
) -> SettleStats {
    const RESETS: u64 = 100;
    let mut e = Settle::new(load::<T>(), 1000);
    let zero = vec![0.0; e.spec().act_dim];
    for s in 0..RESETS {
        let o = e.reset(Some(s));
        let (task, data) = e.inner().parts();
        if let Err(why) = far(&o, task, data) {
            panic!(
                "{} seed {s}: settled state not far from reward: {why}",
                T::NAME
            );
        }
        assert_eq!(e.step(&zero).reward, 0.0, "{} seed {s}", T::NAME);
    }
    let st = e.stats();
    assert_eq!(st.episodes, RESETS);
    assert_eq!(st.unsettled, 0, "{}: {st:?}", T::NAME);
    eprintln!("settling {}: {st:?}", T::NAME);
    st
}

#[test]
fn settled_pendulum_hangs_down() {
    // Reward needs the pole within 8 degrees of upright (zz >= 0.990); "far" is within
    // 25 degrees of hanging straight down (zz <= -0.9), 155 degrees from the reward.
    check_settling::<Pendulum>(|o, _, _| {
        (o[0] <= -0.9)
            .then_some(())
            .ok_or(format!("pole zz {}", o[0]))
    });
}

#[test]
fn settled_acrobot_tip_is_far_from_the_target() {
    // Reward needs the tip within 0.2 of the target; "far" is at least 1.0 (five radii),
    // from the observation's geometry (tip = shoulder + both unit links).
    check_settling::<Acrobot>(|o, task, data| {
        let (x, z) = acrobot_tip(o);
        let d = (x * x + (z - 4.0).powi(2)).sqrt();
        assert!(close(d, task.to_target(data), 1e-9));
        (d >= 1.0)
            .then_some(())
            .ok_or(format!("tip {d} from the target"))
    });
}

#[test]
fn settled_ball_hangs_below_the_cup() {
    // Reward needs the ball inside the target box (centre 0.05 below the cup, half-height
    // 0.05); "far" is the ball's centre at least 0.2 below the box centre, i.e. hanging
    // on the string under the cup. Computed from qpos: ball z = 0.2 + ball_z, box z =
    // 0.6 - 0.05 + cup_z.
    let st = check_settling::<BallInCup>(|o, _, _| {
        let dz = (0.2 + o[3]) - (0.55 + o[1]);
        (dz <= -0.2)
            .then_some(())
            .ok_or(format!("ball {dz} above the box centre"))
    });
    // With zero actions the ball often falls into the cup from dm_control's initial
    // states, so some episodes must have needed a re-reset.
    assert!(st.re_resets > 0, "{st:?}");
}

#[test]
fn settled_hopper_has_fallen() {
    // Reward needs the torso's centre of mass 0.6 above the foot's; "far" is below 0.45.
    check_settling::<Hopper>(|_, task, data| {
        let h = task.height(data);
        (h < 0.45).then_some(()).ok_or(format!("height {h}"))
    });
}

#[test]
fn missing_model_files_name_the_path_and_the_setup_command() {
    let dir = tempfile::tempdir().unwrap();
    for name in TASK_NAMES {
        let err = task_in(dir.path(), name).err().expect("no model there");
        assert!(matches!(err, EnvError::Unavailable { .. }), "{err:?}");
        let msg = err.to_string();
        let path = dir.path().join("suite").join(format!("{name}.xml"));
        assert!(msg.contains(&path.display().to_string()), "{msg}");
        assert!(
            msg.contains("scripts/setup-mujoco") && msg.contains(DIR_VAR),
            "{msg}"
        );
    }
}
