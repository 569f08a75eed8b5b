//! The checkpoint a run writes loads back into a freshly built agent and acts exactly as
//! the trained one (greedy and optimistic actions alike), for RBFDQN and TD3.

use doie::experiment::build::build_agent;
use doie::explore::none::NoExplorer;
use doie::explore::Phase;
use doie::metrics::NullSink;
use doie::prelude::*;
use doie::runs::{run_path, RunDir};

/// Trains 3 tiny PointMaze episodes of `method` on `agent` into a run folder under
/// `root`; returns the settings, the trainer, the task's spec and the folder.
fn trained(
    root: &std::path::Path,
    method: &str,
    agent: Option<&str>,
) -> (Settings, Trainer, EnvSpec, std::path::PathBuf) {
    let settings = SettingsRequest {
        task: Some("pointmaze".into()),
        method: Some(method.into()),
        agent: agent.map(String::from),
        episodes: Some(3),
        overrides: vec![
            "run.updates_per_episode=5".into(),
            "agent.hidden=16".into(),
            "replay.batch_size=16".into(),
        ],
        ..Default::default()
    }
    .resolve()
    .unwrap();
    let mut trainer = Trainer::new(settings.clone()).unwrap();
    let spec = trainer.env().spec().clone();
    let path = run_path(root, "pointmaze", &settings.label(), 0);
    let lock = doie::runs::RunLock::acquire(&path).unwrap();
    let mut dir = RunDir::create(lock, &path, &settings.to_toml(), &spec, false, false).unwrap();
    trainer.run_into(&mut dir, &mut NullSink).unwrap();
    (settings, trainer, spec, path)
}

#[test]
fn a_written_checkpoint_acts_as_the_trained_agent() {
    for agent_kind in ["rbfdqn", "td3"] {
        let tmp = tempfile::tempdir().unwrap();
        let (settings, mut trainer, spec, path) = trained(tmp.path(), "doie", Some(agent_kind));
        let mut restored = build_agent(&settings, &spec).unwrap();
        let ck = doie::runs::Checkpoint::read(&path.join("checkpoint.bin")).unwrap();
        assert_eq!(ck.episode, 3);
        restored.load(&mut ck.section("agent").unwrap()).unwrap();
        // An untrained agent acts differently: the comparison can fail.
        let mut fresh = build_agent(&settings, &spec).unwrap();
        let (mut a, mut b, mut c) = ([0f32; 2], [0f32; 2], [0f32; 2]);
        let mut differs = false;
        for i in 0..50 {
            let obs = [(i % 10) as f32 - 0.4, (i / 5) as f32 * 0.9 - 0.3];
            trainer
                .agent_mut()
                .act(&obs, &mut NoExplorer, Phase::Evaluate, &mut a);
            restored.act(&obs, &mut NoExplorer, Phase::Evaluate, &mut b);
            fresh.act(&obs, &mut NoExplorer, Phase::Evaluate, &mut c);
            assert_eq!(a, b, "{agent_kind}: greedy action at {obs:?}");
            differs |= a != c;
        }
        assert!(
            differs,
            "{agent_kind}: the trained agent differs from an untrained one"
        );
    }
}

#[test]
fn a_written_checkpoint_gives_the_trained_agents_q_values() {
    use doie::agent::rbfdqn::Rbfdqn;
    use doie::experiment::build::rbfdqn_config;
    let tmp = tempfile::tempdir().unwrap();
    let (settings, trainer, spec, path) = trained(tmp.path(), "e-greedy", None);
    // The trained agent's own bytes, and the file's.
    let mut live = Vec::new();
    trainer.agent().save(&mut live).unwrap();
    let ck = doie::runs::Checkpoint::read(&path.join("checkpoint.bin")).unwrap();
    let cfg = rbfdqn_config(&settings, &spec).unwrap();
    let (mut a, mut b, fresh) = (
        Rbfdqn::new(cfg.clone()),
        Rbfdqn::new(cfg.clone()),
        Rbfdqn::new(cfg),
    );
    a.load(&mut live.as_slice()).unwrap();
    b.load(&mut ck.section("agent").unwrap()).unwrap();
    let states: Vec<f32> = (0..40)
        .flat_map(|i| [(i % 8) as f32, (i / 8) as f32 * 1.7])
        .collect();
    let (mut qa, mut qb, mut qf) = (vec![0f32; 40], vec![0f32; 40], vec![0f32; 40]);
    a.greedy_values(&states, 40, &mut qa);
    b.greedy_values(&states, 40, &mut qb);
    let mut fresh = fresh;
    fresh.greedy_values(&states, 40, &mut qf);
    assert_eq!(
        qa, qb,
        "greedy Q-values from the file differ from the trained agent's"
    );
    assert_ne!(
        qa, qf,
        "an untrained agent's values differ: the comparison can fail"
    );
}
