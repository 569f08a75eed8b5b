//! Configuration validation: unknown keys, wrong types and out-of-range values are
//! rejected with a message naming the key, the value and what is allowed.

use doie::choice::canonical_names;
use doie::experiment::presets::Profile;
use doie::experiment::settings::{parse_override, Method, Policy};
use doie::experiment::settings_for;
use doie::explore::knownness::Kernel;

fn err(task: &str, method: &str, sets: &[&str]) -> String {
    let o: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    match settings_for(task, method, Profile::Paper, None, &o) {
        Ok(_) => panic!("expected an error for {sets:?}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn every_preset_of_the_base_tasks_validates() {
    for task in ["pointmaze", "mountaincar"] {
        for m in canonical_names::<Method>() {
            let r = settings_for(task, m, Profile::Paper, None, &[]);
            let shaped = matches!(m, "doie-shaped" | "doie-antishaped" | "reward-shaping");
            // MEGA and OMEGA need a goal position.
            let goal = matches!(m, "omega" | "mega");
            if task == "mountaincar" && goal {
                let e = r.unwrap_err().to_string();
                assert!(e.contains("needs a task with a goal position"), "{e}");
            } else if task == "pointmaze" && shaped {
                assert!(r.is_err(), "{task}/{m} should be rejected");
            } else {
                r.unwrap_or_else(|e| panic!("{task}/{m}: {e}"));
            }
        }
    }
}

#[test]
fn presets_carry_the_papers_numbers() {
    let s = settings_for("pointmaze", "doie", Profile::Paper, None, &[]).unwrap();
    assert_eq!(s.run().episodes, 2000);
    assert_eq!(s.agent().centroids, 30);
    assert_eq!(s.agent().temperature, 0.2);
    assert_eq!(s.doie().d0, 0.1);
    assert_eq!(s.doie().epsilon, 0.001);
    assert_eq!(s.explore().alpha, 0.01);
    assert_eq!(s.bound_scale(), vec![0.1, 0.1]);
    assert_eq!(s.env().max_episode_steps, 50);
    assert_eq!(s.policy(), Policy::EGreedy { decay: 2.75 });
    let p = settings_for("mountaincar", "doie", Profile::Paper, None, &[]).unwrap();
    let r = settings_for("mountaincar", "doie", Profile::Release, None, &[]).unwrap();
    assert_eq!(p.doie().d0, 0.3);
    assert_eq!(r.doie().d0, 0.25);
    assert_eq!(p.run().updates_per_episode, 1000);
    assert_eq!(r.run().updates_per_episode, 200);
    assert_eq!(p.env().max_episode_steps, 80);
}

#[test]
fn overrides_apply_with_types() {
    let o = vec![
        "explore.doie.d0=0.5".to_string(),
        "explore.doie.kernel=normal".to_string(),
        "explore.bound_scale=[0.2, 0.3]".to_string(),
        "run.save_visited=false".to_string(),
        "agent.centroids=7".to_string(),
    ];
    let s = settings_for("pointmaze", "doie", Profile::Paper, None, &o).unwrap();
    assert_eq!(s.doie().d0, 0.5);
    assert_eq!(s.doie().kernel, Kernel::Normal);
    assert_eq!(s.bound_scale(), vec![0.2, 0.3]);
    assert!(!s.run().save_visited);
    assert_eq!(s.agent().centroids, 7);
    // A scalar bound scale broadcasts to the state dimension.
    let s = settings_for(
        "pointmaze",
        "doie",
        Profile::Paper,
        None,
        &["explore.bound_scale=2".into()],
    )
    .unwrap();
    assert_eq!(s.bound_scale(), vec![2.0, 2.0]);
    assert_eq!(s.action_bound_scale(), vec![2.0, 2.0]);
    // A list over state then action dimensions; one over the state only (older
    // files) leaves the actions at 1, with a note.
    let s = settings_for(
        "mountaincar",
        "doie",
        Profile::Paper,
        None,
        &["explore.bound_scale=[0.2, 0.3, 0.4]".into()],
    )
    .unwrap();
    assert_eq!(
        (s.bound_scale(), s.action_bound_scale()),
        (&[0.2, 0.3][..], &[0.4][..])
    );
    assert!(s.notes().is_empty());
    let s = settings_for(
        "mountaincar",
        "doie",
        Profile::Paper,
        None,
        &["explore.bound_scale=[0.2, 0.3]".into()],
    )
    .unwrap();
    assert_eq!(s.action_bound_scale(), vec![1.0]);
    assert!(
        s.notes()[0].contains("action dimensions take 1"),
        "{:?}",
        s.notes()
    );
}

#[test]
fn presets_carry_the_releases_details() {
    let p = |task: &str| settings_for(task, "doie", Profile::Paper, None, &[]).unwrap();
    // Action bound scales (the knownness metric's action factor is bound scale * alpha).
    let s = p("pointmaze");
    assert_eq!(s.action_bound_scale(), vec![0.53, 0.53]);
    assert!((s.action_bound_scale()[0] * s.explore().alpha - 0.0053).abs() < 1e-12);
    let s = p("mountaincar");
    assert_eq!(s.action_bound_scale(), vec![0.5]);
    assert_eq!(s.action_bound_scale()[0] * s.explore().alpha, 0.5);
    // Exploration radii (the release's volume_counting_radius).
    for (task, r) in [
        ("pointmaze", 0.05),
        ("mountaincar", 0.05),
        ("pendulum", 0.1),
        ("acrobot", 0.1),
        ("ball_in_cup", 0.4),
        ("hopper", 3.0),
    ] {
        assert_eq!(p(task).run().exploration_radius, r, "{task}");
    }
    // Acrobot: 1000 physics steps = 500 agent steps at frame skip 2.
    let a = p("acrobot");
    assert_eq!((a.env().max_episode_steps, a.env().frame_skip), (500, 2));
    assert_eq!(p("hopper").env().max_episode_steps, 1000);
    // Scaling: the paper says adaptive on every DMC task, the release fixed but Hopper.
    use doie::explore::knownness::ScalingMode::{Adaptive, Fixed};
    for (task, paper, release) in [
        ("pendulum", Adaptive, Fixed),
        ("acrobot", Adaptive, Fixed),
        ("ball_in_cup", Adaptive, Fixed),
        ("hopper", Adaptive, Adaptive),
    ] {
        let r = settings_for(task, "doie", Profile::Release, None, &[]).unwrap();
        assert_eq!(
            (p(task).explore().scaling, r.explore().scaling),
            (paper, release),
            "{task}"
        );
    }
}

/// The release's run commands (REFERENCE section 5, `commands.txt`) under
/// `--profile release`; the paper's tables stay the default.
#[test]
fn the_release_profile_reaches_the_releases_run_commands() {
    let get = |task: &str, method: &str, agent: Option<&str>, profile| {
        doie::experiment::SettingsRequest {
            task: Some(task.into()),
            method: Some(method.into()),
            agent: agent.map(String::from),
            profile,
            ..Default::default()
        }
        .resolve()
        .unwrap()
    };
    let both = |task: &str, method: &str, agent: Option<&str>| {
        (
            get(task, method, agent, Profile::Paper),
            get(task, method, agent, Profile::Release),
        )
    };
    // OPIQ PointMaze: cell side and C.
    let (p, r) = both("pointmaze", "opiq", None);
    assert_eq!((p.opiq().cell, p.opiq().c), (0.1, 0.001));
    assert_eq!((r.opiq().cell, r.opiq().c), (0.01, 0.01));
    // OPIQ Hopper, RBFDQN and TD3: C 0.0001; TD3's cells 0.3 (paper 0.5).
    let (p, r) = both("hopper", "opiq", None);
    assert_eq!((p.opiq().c, r.opiq().c), (0.001, 1e-4));
    let (p, r) = both("hopper", "opiq", Some("td3"));
    assert_eq!((p.opiq().c, r.opiq().c), (0.001, 1e-4));
    assert_eq!((p.opiq().cell, r.opiq().cell), (0.5, 0.3));
    // OPIQ's longer runs at 1000 updates per episode.
    for (task, episodes) in [("pendulum", 600), ("acrobot", 600), ("ball_in_cup", 350)] {
        let (p, r) = both(task, "opiq", None);
        assert_eq!(p.run().episodes, 300, "{task}");
        assert_eq!(
            (r.run().episodes, r.run().updates_per_episode),
            (episodes, 1000),
            "{task}"
        );
    }
    // MPE: normalised on every control-suite task; Acrobot 0.01 and Hopper 0.0001.
    for (task, paper, release) in [
        ("pendulum", 3000.0, 3000.0),
        ("acrobot", 3.0, 0.01),
        ("ball_in_cup", 10.0, 10.0),
        ("hopper", 0.003, 1e-4),
    ] {
        let (p, r) = both(task, "mpe", None);
        assert_eq!(
            (p.mpe().scaling, r.mpe().scaling),
            (paper, release),
            "{task}"
        );
        assert_eq!(p.mpe().normalize, task == "hopper", "{task}");
        assert!(r.mpe().normalize, "{task}");
    }
    let (p, r) = both("pointmaze", "mpe", None);
    assert!(!p.mpe().normalize && !r.mpe().normalize);
    // TD3 Hopper: RND 0.01 (paper 0.003), DOIE alpha 1.0 (paper: Hopper's 2.0).
    let (p, r) = both("hopper", "rnd", Some("td3"));
    assert_eq!((p.rnd().scaling, r.rnd().scaling), (0.003, 0.01));
    let (p, r) = both("hopper", "doie", Some("td3"));
    assert_eq!((p.explore().alpha, r.explore().alpha), (2.0, 1.0));
    assert_eq!((r.doie().d0, r.doie().epsilon), (1.0, 0.5));
}

#[test]
fn unknown_keys_are_named_with_suggestions() {
    let e = err("pointmaze", "doie", &["explore.d00=1"]);
    assert!(
        e.contains("explore.d00") && e.contains("did you mean 'explore.doie.d0'"),
        "{e}"
    );
    let e = err("pointmaze", "doie", &["d0=1"]);
    assert!(e.contains("did you mean 'explore.doie.d0'"), "{e}");
    let e = err("pointmaze", "doie", &["bogus.key=1"]);
    assert!(e.contains("bogus.key") && e.contains("[explore]"), "{e}");
}

#[test]
fn wrong_types_and_ranges_are_rejected_with_what_is_allowed() {
    let e = err("pointmaze", "doie", &["explore.doie.epsilon=-0.1"]);
    assert!(
        e.contains("explore.doie.epsilon") && e.contains("-0.1") && e.contains("[0, 3.4e38]"),
        "{e}"
    );
    let e = err("pointmaze", "doie", &["explore.doie.d0=0"]);
    assert!(
        e.contains("explore.doie.d0") && e.contains("(0, 3.4e38]"),
        "{e}"
    );
    // The knownness works in f32: values beyond its range are refused too.
    let e = err("pointmaze", "doie", &["explore.doie.epsilon=1e39"]);
    assert!(
        e.contains("explore.doie.epsilon") && e.contains("[0, 3.4e38]"),
        "{e}"
    );
    // No clipping is a value of its own.
    assert!(settings_for(
        "pointmaze",
        "doie",
        Profile::Paper,
        None,
        &["agent.reward_clip=inf".into()]
    )
    .is_ok());
    let e = err("pointmaze", "doie", &["agent.temperature=0"]);
    assert!(
        e.contains("agent.temperature") && e.contains("(0, 3.4e38]"),
        "{e}"
    );
    let e = err("pointmaze", "doie", &["agent.centroids=2.5"]);
    assert!(
        e.contains("agent.centroids") && e.contains("integer"),
        "{e}"
    );
    let e = err("pointmaze", "doie", &["explore.doie.kernel=gauss"]);
    assert!(e.contains("gauss") && e.contains("polynomial"), "{e}");
    let e = err("pointmaze", "doie", &["run.save_visited=yes"]);
    assert!(e.contains("true or false"), "{e}");
    let e = err("pointmaze", "doie", &["explore.bound_scale=[1, 2, 3]"]);
    assert!(e.contains("2 state then 2 action dimensions"), "{e}");
    let e = err("pointmaze", "doie", &["agent.tau=1.5"]);
    assert!(e.contains("[0, 1]"), "{e}");
    let e = err("pointmaze", "doie", &["explore.doie.d0=nan"]);
    assert!(e.contains("explore.doie.d0"), "{e}");
}

#[test]
fn inconsistent_settings_are_rejected() {
    let e = err("pointmaze", "doie-shaped", &[]);
    assert!(e.contains("mountaincar"), "{e}");
    let e = err("pointmaze", "random", &["explore.kind=doie"]);
    assert!(e.contains("random"), "{e}");
    let e = err("nowhere", "doie", &[]);
    assert!(e.contains("nowhere") && e.contains("pointmaze"), "{e}");
    let e = err("pointmaze", "magic", &[]);
    assert!(e.contains("magic") && e.contains("doie-shaped"), "{e}");
    // Overrides may not change the task or method the run is filed under.
    let e = err("pointmaze", "doie", &["run.task=mountaincar"]);
    assert!(e.contains("--task"), "{e}");
    let e = err("pointmaze", "doie", &["run.method=opt-bias"]);
    assert!(e.contains("--method"), "{e}");
    // A method preset that does not apply names the method, not a setting the user
    // never wrote.
    let e = err("pointmaze", "doie-shaped", &[]);
    assert!(
        e.contains("method 'doie-shaped'") && e.contains("mountaincar"),
        "{e}"
    );
    // A batch larger than the buffer would never update.
    let e = err("pointmaze", "doie", &["replay.buffer_size=100"]);
    assert!(
        e.contains("replay.batch_size") && e.contains("never update"),
        "{e}"
    );
    // A negative seed from a flag gets the setting's range error.
    let r = doie::experiment::SettingsRequest {
        task: Some("pointmaze".into()),
        method: Some("doie".into()),
        seed: Some(-1),
        ..Default::default()
    };
    let e = r.resolve().unwrap_err().to_string();
    assert!(e.contains("run.seed"), "{e}");
    // Sizes that cannot fit in memory are refused before anything is allocated, naming
    // the setting.
    for (set, key) in [
        ("agent.hidden=100000", "agent.hidden"),
        ("replay.buffer_size=1000000000000", "replay.buffer_size"),
        ("agent.centroids=1000000000", "agent.centroids"),
    ] {
        let e = err("pointmaze", "doie", &[set, "replay.batch_size=256"]);
        assert!(e.contains(key) && e.contains("GiB"), "{set}: {e}");
    }
    // The plain method's old name is an alias: it resolves to e-greedy, and a file
    // naming one agrees with a flag naming the other.
    let s = settings_for("pointmaze", "rbfdqn", Profile::Paper, None, &[]).unwrap();
    assert_eq!(s.method(), Method::EGreedy);
    assert!(s.to_toml().contains("method = \"e-greedy\""));
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("old.toml");
    std::fs::write(&f, "[run]\ntask = \"pointmaze\"\nmethod = \"rbfdqn\"\n").unwrap();
    let r = doie::experiment::SettingsRequest {
        method: Some("e-greedy".into()),
        config: Some(f),
        ..Default::default()
    };
    assert_eq!(r.resolve().unwrap().method(), Method::EGreedy);
    // Enum settings have no fallback: an unknown name is an error listing the names.
    let e = err("pointmaze", "doie", &["noise.kind=loud"]);
    assert!(
        e.contains("noise.kind") && e.contains("e_greedy, gaussian, greedy"),
        "{e}"
    );
    let e = err("mountaincar", "doie", &["explore.q_max_shape=shaping"]);
    assert!(e.contains("shaped, shaped-strict, antishaped"), "{e}");
}

#[test]
fn malformed_overrides_are_rejected() {
    assert!(parse_override("explore.doie.d0").is_err());
    assert!(parse_override("=3").is_err());
    assert!(parse_override("explore.doie.d0=").is_err());
    let (k, v) = parse_override(" explore.doie.d0 = 0.25 ").unwrap();
    assert_eq!(k, "explore.doie.d0");
    assert_eq!(v.as_float(), Some(0.25));
}

#[test]
fn config_files_are_validated_too() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("c.toml");
    std::fs::write(&p, "[explore]\nd0 = 0.7\n").unwrap();
    let s = settings_for("pointmaze", "doie", Profile::Paper, Some(&p), &[]).unwrap();
    assert_eq!(s.doie().d0, 0.7);
    std::fs::write(&p, "[explore]\nd0 = \"big\"\n").unwrap();
    let e = settings_for("pointmaze", "doie", Profile::Paper, Some(&p), &[])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("explore.doie.d0") && e.contains("\"big\""),
        "{e}"
    );
    std::fs::write(&p, "d0 = 0.7\n").unwrap();
    let e = settings_for("pointmaze", "doie", Profile::Paper, Some(&p), &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("d0") && e.contains("explore.doie.d0"), "{e}");
    std::fs::write(&p, "[explore\n").unwrap();
    let e = settings_for("pointmaze", "doie", Profile::Paper, Some(&p), &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("not valid TOML"), "{e}");
    // A resolved config round-trips.
    let s = settings_for(
        "mountaincar",
        "doie",
        Profile::Paper,
        None,
        &["explore.doie.d0=0.123".into()],
    )
    .unwrap();
    std::fs::write(&p, s.to_toml()).unwrap();
    let s2 = settings_for("mountaincar", "doie", Profile::Paper, Some(&p), &[]).unwrap();
    assert_eq!(s, s2);
    // Old key names still work in files, with a note naming the new one.
    std::fs::write(&p, "[agent]\nbatch_size = 64\npolicy = \"greedy\"\n").unwrap();
    let s = settings_for("pointmaze", "doie", Profile::Paper, Some(&p), &[]).unwrap();
    assert_eq!(s.replay().batch_size, 64);
    assert_eq!(s.policy(), Policy::Greedy);
    assert!(s.notes().iter().any(|n| n.contains("replay.batch_size")));
    assert!(s.notes().iter().any(|n| n.contains("noise.kind")));
}

#[test]
fn omega_profiles_and_refusals() {
    let get = |s: &doie::experiment::settings::Settings, k: &str| s.get(k).unwrap().to_string();
    let ours = settings_for("pointmaze", "omega", Profile::Paper, None, &[]).unwrap();
    let mrl = settings_for("pointmaze", "omega", Profile::Mrl, None, &[]).unwrap();
    assert_eq!(get(&ours, "agent.kind"), "\"ddpg\"");
    assert_eq!(get(&ours, "replay.batch_size"), "256");
    assert_eq!(get(&ours, "run.updates_per_episode"), "50");
    assert_eq!(get(&mrl, "replay.batch_size"), "2000");
    assert_eq!(get(&mrl, "omega.updates_per_step"), "true");
    for (k, v) in [
        ("agent.hidden", "512"),
        ("agent.gamma", "0.98"),
        ("agent.tau", "0.05"),
    ] {
        assert_eq!(
            (get(&ours, k), get(&mrl, k)),
            (v.to_string(), v.to_string()),
            "{k}"
        );
    }
    // MEGA and OMEGA run on DDPG only, and DDPG on them only.
    for (m, set) in [
        ("omega", "agent.kind=td3"),
        ("doie", "agent.kind=ddpg"),
        ("mega", "run.reward_free=true"),
    ] {
        let e = settings_for("pointmaze", m, Profile::Paper, None, &[set.to_string()]);
        assert!(e.is_err(), "{m} with {set}");
    }
}
