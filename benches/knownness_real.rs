//! Knownness on the data DOIE sees: covering sets saved by real runs (and, for Hopper,
//! built from a run's visited states), queried as an update queries them: 256 next
//! states from the run's `visited.csv`, each with N candidate actions (the task's
//! centroid count; uniform in the action bounds, as the centroids of an early
//! network spread), N consecutive queries sharing their state.
//!
//! `cargo bench --bench knownness_real [--features mujoco] -- RUN_DIR[:N_POINTS,...] ...`
//!
//! - A DOIE run folder with a `checkpoint.bin` (finished or still running): the
//!   covering set and scaling of the checkpoint, and the queries of a real update: the
//!   agent of the checkpoint makes one update on a batch from its replay buffer, and
//!   the candidates it hands the explorer (for RBFDQN each next state with the target
//!   network's N centroids) are recorded. The MuJoCo tasks need `--features mujoco`.
//! - A DOIE run folder (with `covering_set.csv` and `knownness.json`): its covering
//!   set and scaling as saved.
//! - Any other run folder: a covering set of its visited states, each with a uniform
//!   action, under the task's DOIE preset scaling, at epsilon 0 (every distinct point),
//!   truncated to each of the `N_POINTS` sizes given (e.g. `runs/hopper/random/seed0:100000,300000`).
//!
//! `DOIE_BENCH_HINTED=1`: for a checkpoint, only the hinted call (see
//! `hinted_call`); `DOIE_BENCH_AGE=N`: its updates between visits.
//!
//! Per set: the index build (every point inserted, one tree), the batch of one update
//! on the k-d tree and on the scan (checked equal bit for bit), and the batch against
//! one update of the plain agent on the task's shapes. For a checkpoint, also the
//! update's own call to the run's explorer, twice: every candidate's optimistic value
//! and each state's argmax (the `Explorer` default), and DOIE's bounded search of
//! each state's best candidate (`explore::optimistic`), checked equal bit for bit; and
//! whole updates of the checkpoint's own agent on that batch, plain and with the
//! explorer, against a fresh agent's plain update on the same batch.

mod support;

use std::path::Path;

use doie::csv::{self, ReadOptions};
use doie::explore::doie::files as io;
use doie::explore::knownness::{CoveringSet, IndexKind, Kernel, Knownness, NearestIndex, Scaling};
use rand::Rng as _;
use support::{human, machine_line, paired, report, report_paired, time};

const STATES: usize = 256;

fn load_states(dir: &Path, obs_dim: usize) -> Vec<f32> {
    let t: csv::NumberTable<f64> = csv::read(
        &dir.join("visited.csv"),
        &ReadOptions {
            what: "episode,step, then the state",
            ..ReadOptions::default()
        },
    )
    .expect("visited.csv");
    t.iter_rows()
        .filter(|r| r[1] > 0.0)
        .flat_map(|r| r[2..2 + obs_dim].iter().map(|&x| x as f32))
        .collect()
}

/// The scaled covering points and the scaled queries.
struct Case {
    name: String,
    dim: usize,
    points: Vec<f32>,
    queries: Vec<f32>,
    candidates: usize,
    act: usize,
    /// The covering radius of the run (scaled units; 0 for sets built here).
    epsilon: f32,
    /// The update's own call to the explorer (checkpoint cases only).
    update: Option<UpdateCall>,
}

/// The explorer of a checkpoint and the candidates one update of its agent handed it.
struct UpdateCall {
    explorer: Box<dyn doie::explore::Explorer>,
    /// The checkpoint's trainer (its agent) and the batch of the recorded update.
    trainer: doie::experiment::Trainer,
    batch: doie::replay::Batch,
    /// A fresh agent of the run's settings (untrained).
    fresh: Box<dyn doie::agent::Agent>,
    n: usize,
    obs: usize,
    states: Vec<f32>,
    actions: Vec<f32>,
    /// The target network's Q at the candidates, before optimism.
    q: Vec<f32>,
    /// A DOIE explorer over the checkpoint's covering set, for [`hinted_call`].
    doie: doie::explore::doie::DoieExplorer,
    /// The replay slots of the batch's transitions (the batch itself has none, so
    /// that repeated updates on it take no hints from each other).
    slots: Vec<u32>,
}

fn queries(
    states: &[f32],
    obs: usize,
    act: usize,
    n: usize,
    factors: &[f64],
    seed: u64,
) -> Vec<f32> {
    let mut r = doie::rng::stream(seed, "bench-real-queries");
    let rows = states.len() / obs;
    let mut q = Vec::with_capacity(STATES * n * (obs + act));
    for _ in 0..STATES {
        let s = &states[r.gen_range(0..rows) * obs..][..obs];
        for _ in 0..n {
            q.extend(
                s.iter()
                    .zip(factors)
                    .map(|(&x, &f)| (f64::from(x) * f) as f32),
            );
            for f in &factors[obs..] {
                q.push((r.gen_range(-1.0f64..1.0) * f) as f32);
            }
        }
    }
    q
}

fn cases(arg: &str) -> Vec<Case> {
    let (dir, sizes) = match arg.split_once(':') {
        Some((d, s)) => (d, s.split(',').map(|x| x.parse().expect("size")).collect()),
        None => (arg, Vec::<usize>::new()),
    };
    let dir = Path::new(dir);
    let spec: doie::env::EnvSpec =
        serde_json::from_str(&std::fs::read_to_string(dir.join("spec.json")).expect("spec.json"))
            .expect("spec");
    let (obs, act) = (spec.obs_dim, spec.act_dim);
    let config: toml::Table = std::fs::read_to_string(dir.join("config.toml"))
        .expect("config.toml")
        .parse()
        .expect("toml");
    let task = config["run"]["task"].as_str().expect("task").to_string();
    let settings = doie::experiment::settings_for(
        &task,
        "doie",
        doie::experiment::presets::Profile::Paper,
        None,
        &[],
    )
    .expect("preset");
    let centroids = settings.agent().centroids;
    if dir.join(doie::runs::CHECKPOINT_FILE).exists()
        && config["run"]["method"].as_str() == Some("doie")
    {
        match from_checkpoint(dir, &task) {
            Ok(c) => return vec![c],
            Err(e) => println!(
                "   ({}: {e}; its saved covering set instead)",
                dir.display()
            ),
        }
    }
    let states = load_states(dir, obs);
    if dir.join(doie::runs::META_FILE).exists() {
        let k = io::load(
            &dir.join(doie::runs::COVER_FILE),
            &dir.join(doie::runs::META_FILE),
            IndexKind::BruteForce,
        )
        .expect("covering set");
        let cover = k.cover();
        let f = cover.scaling().factors.clone();
        let mut pts = Vec::with_capacity(cover.points().len());
        let mut s = vec![0f32; obs + act];
        for p in cover.points().chunks_exact(obs + act) {
            cover.scaling().apply(p, &mut s);
            pts.extend_from_slice(&s);
        }
        return vec![Case {
            name: format!("{task} ({}-D) saved covering set", obs + act),
            dim: obs + act,
            points: pts,
            queries: queries(&states, obs, act, centroids, &f, 1),
            candidates: centroids,
            act,
            epsilon: cover.epsilon(),
            update: None,
        }];
    }
    // Visited states with uniform actions, under the preset's fixed factors.
    let cfg = doie::experiment::build::doie_config(&settings);
    let f = cfg.base_factors(obs, act);
    let mut r = doie::rng::stream(7, "bench-real-actions");
    let rows = states.len() / obs;
    let mut all = Vec::with_capacity(rows * (obs + act));
    for i in 0..rows {
        for (x, fa) in states[i * obs..(i + 1) * obs].iter().zip(&f) {
            all.push((f64::from(*x) * fa) as f32);
        }
        for fa in &f[obs..] {
            all.push((r.gen_range(-1.0f64..1.0) * fa) as f32);
        }
    }
    let d = obs + act;
    sizes
        .iter()
        .map(|&n| Case {
            name: format!("{task} ({d}-D) visited states + uniform actions, {n} points"),
            dim: d,
            points: all[..n.min(rows) * d].to_vec(),
            queries: queries(&states, obs, act, centroids, &f, 2),
            candidates: centroids,
            act,
            epsilon: 0.0,
            update: None,
        })
        .collect()
}

/// Records the candidates an update hands its explorer (and makes it optimistic).
struct Recorder {
    queries: Vec<f32>,
    states: Vec<f32>,
    actions: Vec<f32>,
    q: Vec<f32>,
    k: usize,
}

impl Recorder {
    fn new() -> Self {
        Recorder {
            queries: Vec::new(),
            states: Vec::new(),
            actions: Vec::new(),
            q: Vec::new(),
            k: 1,
        }
    }
}

impl doie::explore::Explorer for Recorder {
    fn name(&self) -> &str {
        "recorder"
    }
    fn is_optimistic(&self, phase: doie::explore::Phase) -> bool {
        phase == doie::explore::Phase::Bootstrap
    }
    fn optimistic_values(
        &mut self,
        _phase: doie::explore::Phase,
        c: &doie::explore::Candidates<'_>,
        q: &mut [f32],
    ) {
        self.q = q.to_vec();
        self.states = c.states.to_vec();
        self.actions = c.actions.to_vec();
        self.k = c.k;
        self.queries.clear();
        for j in 0..c.n {
            for a in
                c.actions[j * c.k * c.act_dim..(j + 1) * c.k * c.act_dim].chunks_exact(c.act_dim)
            {
                self.queries
                    .extend_from_slice(&c.states[j * c.obs_dim..(j + 1) * c.obs_dim]);
                self.queries.extend_from_slice(a);
            }
        }
    }
}

/// Updates between two samplings of the same transition, on average: the replay
/// buffer's transitions over the batch size (about 250 at Hopper's episode 60, with
/// 60,000 transitions and batches of 256; 660 at episode 170). `DOIE_BENCH_AGE` sets
/// it instead.
fn hint_age(transitions: usize, batch: usize) -> usize {
    match std::env::var("DOIE_BENCH_AGE") {
        Ok(v) => match v.parse::<usize>() {
            Ok(n) if n > 0 => n,
            _ => {
                eprintln!("DOIE_BENCH_AGE must be a positive whole number of updates, not {v:?}");
                std::process::exit(2);
            }
        },
        Err(_) => (transitions / batch.max(1)).max(1),
    }
}

/// The TD target's call as training makes it on a state seen before: a DOIE explorer
/// over the checkpoint's covering set handles the recorded update's candidates under
/// their replay slots twice (the first call keeps the rows it finds as their hints,
/// the second builds neighbour lists from them); the agent makes `age` updates on
/// other batches; then the same next states come again with the target network's new
/// centroids. Times the explorer's call on those without keys (no hints), with the
/// kept hints, and with the hints and the lists, each put back before each call (a
/// call replaces them), in alternating blocks; and the call with both against the
/// checkpoint agent's plain update on the recorded batch the same way. Checks that every call gives the
/// answers of the run's own explorer. The covering set does not grow meanwhile, as it
/// would in a run (by about a quarter of an episode's points). Last, both explorers
/// observe one transition 1% past the top of coordinate 0's range, which rescales the
/// set (and adds that row), and the calls without and with the lists of the scaling
/// before are timed again.
fn hinted_call(u: &mut UpdateCall, k: usize, act: usize, age: usize) -> Hinted {
    use doie::explore::knownness::StateLists;
    use doie::explore::knownness::NO_ROW;
    use doie::explore::{Candidates, Explorer as _, Phase};
    let n = u.n;
    let keys = u.slots.clone();
    let (obs, keys_ref) = (u.obs, &keys[..]);
    let cands = move |states, actions, hinted: bool| Candidates {
        n,
        k,
        obs_dim: obs,
        act_dim: act,
        states,
        actions,
        keys: hinted.then_some(keys_ref),
    };
    let (mut q, mut best) = (u.q.clone(), vec![(0usize, 0f32); n]);
    // Two visits: the first finds the hints, the second (from them) builds the lists
    // (on whatever the dimension: the timed calls set them on or off).
    u.doie.set_lists(true);
    for _ in 0..2 {
        q.copy_from_slice(&u.q);
        u.doie.optimistic_argmax(
            Phase::Bootstrap,
            &cands(&u.states, &u.actions, true),
            &mut q,
            &mut best,
        );
    }
    let mut kept = vec![NO_ROW; n * k];
    let mut kept_lists = vec![StateLists::default(); n];
    u.doie
        .hints_mut()
        .gather(&keys, k, &mut kept, &mut kept_lists);
    let mut other = doie::replay::Batch::new(n, u.obs, act);
    let mut r = doie::rng::stream(5, "bench-real-hints");
    for _ in 0..age {
        u.trainer.replay().sample_into(&mut r, &mut other);
        u.trainer.agent_mut().update(&other, u.explorer.as_mut());
    }
    let mut rec = Recorder::new();
    u.trainer.agent_mut().update(&u.batch, &mut rec);
    // The answers of the run's own explorer (again after the rescaling below).
    let answers = |explorer: &mut dyn doie::explore::Explorer| {
        let (mut q, mut want) = (rec.q.clone(), vec![(0usize, 0f32); n]);
        explorer.optimistic_argmax(
            Phase::Bootstrap,
            &cands(&rec.states, &rec.actions, false),
            &mut q,
            &mut want,
        );
        want
    };
    let want = std::cell::RefCell::new(answers(u.explorer.as_mut()));
    let state = std::cell::RefCell::new((&mut u.doie, q, best));
    // The call without keys (no hints, no lists), or with the kept hints and, if
    // `lists`, the kept lists put back first.
    let call = |hinted: bool, lists: bool| {
        let (doie, q, best) = &mut *state.borrow_mut();
        if hinted {
            let l: &[StateLists] = if lists { &kept_lists } else { &[] };
            doie.hints_mut().store(&keys, k, &kept, l);
        }
        doie.set_lists(lists);
        q.copy_from_slice(&rec.q);
        doie.optimistic_argmax(
            Phase::Bootstrap,
            &cands(&rec.states, &rec.actions, hinted),
            q,
            best,
        );
        let same = best
            .iter()
            .zip(want.borrow().iter())
            .all(|(a, b)| a.0 == b.0 && a.1.to_bits() == b.1.to_bits());
        assert!(same, "the hinted call's answers differ");
    };
    let against_none = paired(6, 3, || call(false, false), || call(true, false));
    let lists = paired(6, 3, || call(true, false), || call(true, true));
    // How many of the kept lists serve the winner's query now.
    let served_now = || {
        let (doie, _, _) = &mut *state.borrow_mut();
        let kn = doie.knownness();
        let cover = kn.cover();
        let f = &cover.scaling().factors;
        let want = want.borrow();
        (0..n)
            .filter(|&i| {
                let j = want[i].0;
                let s = &rec.states[i * obs..(i + 1) * obs];
                let a = &rec.actions[(i * k + j) * act..(i * k + j + 1) * act];
                let x: Vec<f32> = s
                    .iter()
                    .chain(a)
                    .zip(f)
                    .map(|(&v, &fa)| (f64::from(v) * fa) as f32)
                    .collect();
                kept_lists[i].answers(cover, j, &x)
            })
            .count()
    };
    let served = served_now();
    let trainer = &mut u.trainer;
    let batch = &u.batch;
    let against_update = paired(
        6,
        3,
        || {
            trainer
                .agent_mut()
                .update(batch, &mut doie::explore::none::NoExplorer);
        },
        || call(true, true),
    );
    // A rescaling, as an episode that widens a state coordinate's observed range
    // gives a run: both explorers observe one transition 1% past the top of
    // coordinate 0's range; the kept lists, of the scaling before, then carry over.
    let rescaled = {
        let (doie, _, _) = &mut *state.borrow_mut();
        let sc = doie.knownness().cover().scaling();
        let (lo, hi) = (sc.min[0], sc.max[0]);
        let mut st = rec.states[..obs].to_vec();
        st[0] = (hi + 0.01 * (hi - lo)) as f32;
        let ep = doie::replay::Episode {
            states: st.clone(),
            actions: rec.actions[..act].to_vec(),
            rewards: vec![0.0],
            next_states: st,
            terminals: vec![false],
            ..doie::replay::Episode::new(obs, act)
        };
        let before = doie.knownness().cover().rebuilds();
        doie.observe_episode(&ep);
        u.explorer.observe_episode(&ep);
        doie.knownness().cover().rebuilds() > before
    };
    assert!(rescaled, "the episode rescaled the covering set");
    *want.borrow_mut() = answers(u.explorer.as_mut());
    let after_rescaling = paired(6, 3, || call(true, false), || call(true, true));
    let served_rescaled = served_now();
    Hinted {
        against_none,
        lists,
        after_rescaling,
        served_rescaled,
        against_update,
        kept: kept_lists.iter().filter(|l| l.is_some()).count(),
        served,
    }
}

/// Whether `DOIE_BENCH_HINTED=1` asks for the hinted call alone (the part that the
/// checkpoint's hint age decides; skips the covering set at epsilon 0, the scans and
/// the module call).
fn hinted_only() -> bool {
    match std::env::var("DOIE_BENCH_HINTED") {
        Err(_) => false,
        Ok(v) if v == "0" => false,
        Ok(v) if v == "1" => true,
        Ok(v) => {
            eprintln!("DOIE_BENCH_HINTED must be 1 (the hinted call alone) or 0, not {v:?}");
            std::process::exit(2);
        }
    }
}

/// Runs [`hinted_call`] at the checkpoint's hint age and prints its timings.
fn report_hinted(u: &mut UpdateCall, k: usize, act: usize) -> Hinted {
    let age = hint_age(u.trainer.replay().len(), u.n);
    let h = hinted_call(u, k, act, age);
    report_paired(
        &format!("   {age} updates later, the same states, no hints"),
        &format!("   {age} updates later, the same states, hinted"),
        &h.against_none,
    );
    report_paired(
        &format!("   {age} updates later, hinted, no neighbour lists"),
        &format!("   {age} updates later, hinted, with the lists"),
        &h.lists,
    );
    println!(
        "   neighbour lists kept: {} of {} states; serving the winner's query: {}",
        h.kept, u.n, h.served
    );
    report_paired(
        "   the checkpoint agent's update, plain",
        "   the hinted call, with the lists",
        &h.against_update,
    );
    report_paired(
        "   after a rescaling (coordinate 0's range 1% wider), hinted, no lists",
        "   after a rescaling, hinted, with the lists of the scaling before",
        &h.after_rescaling,
    );
    println!(
        "   winners the lists of the scaling before serve after it: {}",
        h.served_rescaled
    );
    h
}

/// [`hinted_call`]'s timings: the call from no hints against the hinted one, and the
/// checkpoint agent's plain update against the hinted call.
struct Hinted {
    against_none: support::Paired,
    /// The hinted call without lists against the one with them.
    lists: support::Paired,
    /// The same after a rescaling (the kept lists of the scaling before), and the
    /// winners they serve then.
    after_rescaling: support::Paired,
    served_rescaled: usize,
    against_update: support::Paired,
    /// States with a kept list, and those whose list serves their winner's query.
    kept: usize,
    served: usize,
}

/// The covering set of a DOIE run's checkpoint and the (scaled) queries of one update
/// of its agent on a batch from its replay buffer.
fn from_checkpoint(dir: &Path, task: &str) -> Result<Case, String> {
    use doie::explore::knownness::Knownness;
    let settings = doie::experiment::SettingsRequest {
        config: Some(dir.join(doie::runs::CONFIG_FILE)),
        ..Default::default()
    }
    .resolve()
    .map_err(|e| e.to_string())?;
    let ck = doie::runs::Checkpoint::read(&dir.join(doie::runs::CHECKPOINT_FILE))
        .map_err(|e| e.to_string())?;
    let mut data = doie::runs::load_run(dir).map_err(|e| e.to_string())?;
    data.rows.truncate(ck.episode as usize);
    let mut t = doie::experiment::Trainer::resume(settings.clone(), &ck, data.rows, "checkpoint")
        .map_err(|e| format!("{e} (MuJoCo tasks need --features mujoco)"))?;
    let spec = t.env().spec().clone();
    let (obs, act) = (spec.obs_dim, spec.act_dim);
    let cfg = doie::experiment::build::doie_config(&settings);
    let mut k = Knownness::new(&cfg, obs, act).expect("DOIE settings");
    let bytes = ck.section("explorer").expect("explorer section");
    k.load_state(&mut doie::persist::Decoder::new(bytes, "explorer"))
        .expect("covering set");
    let mut explorer =
        doie::experiment::build::build_explorer(&settings, &spec).map_err(|e| e.to_string())?;
    explorer
        .load_state(&mut doie::persist::Decoder::new(bytes, "explorer"))
        .expect("explorer state");
    let mut batch = doie::replay::Batch::new(STATES, obs, act);
    let mut r = doie::rng::stream(3, "bench-real-batch");
    t.replay().sample_into(&mut r, &mut batch);
    // No slots in the batch: repeated updates on it must not take hints from each
    // other (`hinted_call` keys its calls itself).
    let slots = std::mem::replace(&mut batch.slots, vec![doie::replay::NO_SLOT; STATES]);
    let mut rec = Recorder::new();
    t.agent_mut().update(&batch, &mut rec);
    let d = obs + act;
    let (points, queries, epsilon) = {
        let cover = k.cover();
        let scale = |raw: &[f32]| {
            let mut out = Vec::with_capacity(raw.len());
            let mut s = vec![0f32; d];
            for p in raw.chunks_exact(d) {
                cover.scaling().apply(p, &mut s);
                out.extend_from_slice(&s);
            }
            out
        };
        (scale(cover.points()), scale(&rec.queries), cover.epsilon())
    };
    let doie = doie::explore::doie::DoieExplorer::from_knownness(
        k,
        doie::experiment::build::q_max_provider(&settings),
        cfg.clip_targets,
    );
    Ok(Case {
        name: format!(
            "{task} ({d}-D) checkpoint after episode {}, the {:?} agent's own queries",
            ck.episode,
            settings.agent().kind
        ),
        dim: d,
        points,
        queries,
        candidates: rec.k,
        act,
        epsilon,
        update: Some(UpdateCall {
            explorer,
            trainer: t,
            batch,
            fresh: doie::experiment::build::build_agent(&settings, &spec)
                .map_err(|e| e.to_string())?,
            n: STATES,
            obs,
            states: rec.states,
            actions: rec.actions,
            q: rec.q,
            doie,
            slots,
        }),
    })
}

/// One update of the plain agent (no exploration method) at a task's shapes.
fn update_time(obs: usize, act: usize, centroids: usize) -> support::Timing {
    use doie::agent::Agent as _;
    let mut rng = doie::rng::stream(1, "bench-real-update");
    let mut b = doie::replay::Batch::new(256, obs, act);
    for x in b.states.iter_mut().chain(b.next_states.iter_mut()) {
        *x = rng.gen_range(-1.0..1.0);
    }
    for x in &mut b.actions {
        *x = rng.gen_range(-0.95..0.95);
    }
    let mut cfg = doie::agent::rbfdqn::RbfdqnConfig::release(obs, act, vec![1.0; act], 7);
    cfg.centroids = centroids;
    let mut agent = doie::agent::rbfdqn::Rbfdqn::new(cfg);
    time(3, 15, || {
        agent.update(&b, &mut doie::explore::none::NoExplorer);
    })
}

/// Writes a case for `scripts/knownness_sklearn.py`: `NAME.points.f32` and
/// `NAME.queries.f32` (little-endian rows), `NAME.nearest.f32` (the scan's squared
/// distances) and `NAME.json` (dimension and counts).
fn dump(dir: &Path, c: &Case, nearest: &[f32]) {
    std::fs::create_dir_all(dir).expect("dump folder");
    let name: String = c
        .name
        .chars()
        .map(|ch| if ch.is_ascii_alphanumeric() { ch } else { '_' })
        .collect();
    let bytes = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    for (ext, v) in [
        ("points", &c.points[..]),
        ("queries", &c.queries[..]),
        ("nearest", nearest),
    ] {
        std::fs::write(dir.join(format!("{name}.{ext}.f32")), bytes(v)).expect("dump");
    }
    let meta = serde_json::json!({
        "name": c.name, "dim": c.dim, "points": c.points.len() / c.dim,
        "queries": c.queries.len() / c.dim, "candidates": c.candidates,
    });
    std::fs::write(dir.join(format!("{name}.json")), meta.to_string()).expect("dump");
}

/// The states (one per group of `k` candidates) and the candidates' actions of
/// concatenated queries of dimension `dim` whose first `shared` coordinates are the state.
fn split_candidates(queries: &[f32], dim: usize, shared: usize, k: usize) -> (Vec<f32>, Vec<f32>) {
    let mut states = Vec::new();
    let mut actions = Vec::new();
    for (row, q) in queries.chunks_exact(dim).enumerate() {
        if row % k == 0 {
            states.extend_from_slice(&q[..shared]);
        }
        actions.extend_from_slice(&q[shared..]);
    }
    (states, actions)
}

fn build(points: &[f32], dim: usize, kind: IndexKind) -> NearestIndex {
    let mut idx = NearestIndex::new(dim, kind);
    for p in points.chunks_exact(dim) {
        idx.insert_deferred(p);
    }
    idx.compact();
    idx
}

fn main() {
    println!("{}; one thread\n", machine_line());
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    if args.is_empty() {
        println!("usage: cargo bench --bench knownness_real -- RUN_DIR[:N,...] ...");
        return;
    }
    for a in &args {
        for mut c in cases(a) {
            let mut bounded_secs = None;
            let mut hinted_secs = None;
            let n = c.points.len() / c.dim;
            if hinted_only() {
                println!("== {}: {n} points, the hinted call only", c.name);
                match &mut c.update {
                    Some(u) => {
                        report_hinted(u, c.candidates, c.act);
                    }
                    None => println!("   (not a run's checkpoint: no update to time)"),
                }
                continue;
            }
            println!(
                "== {}: {n} points, {} queries ({STATES} states x {})",
                c.name,
                c.queries.len() / c.dim,
                c.candidates
            );
            let t0 = std::time::Instant::now();
            let tree = build(&c.points, c.dim, IndexKind::KdTree);
            println!("   k-d tree build: {}", human(t0.elapsed().as_secs_f64()));
            // The covering set at epsilon 0 (every distinct point), episode by episode
            // of 1000 points, as a run builds it (points already scaled: factors 1).
            let t0 = std::time::Instant::now();
            let mut cover =
                CoveringSet::new(0.0, Scaling::fixed(vec![1.0; c.dim]), IndexKind::Auto);
            for ep in c.points.chunks(1000 * c.dim) {
                cover.add_episode(ep);
            }
            println!(
                "   covering set at epsilon 0, 1000 points per episode: {} ({} kept)",
                human(t0.elapsed().as_secs_f64()),
                cover.len()
            );
            let scan = build(&c.points, c.dim, IndexKind::BruteForce);
            let nq = c.queries.len() / c.dim;
            let (mut a, mut b) = (vec![0f32; nq], vec![0f32; nq]);
            let tt = time(1, 7, || tree.nearest_sq_batch(&c.queries, &mut a));
            report("   one update's batch, k-d tree", &tt);
            let mut g = vec![0f32; nq];
            let shared = c.dim - c.act;
            let tg = time(1, 7, || {
                tree.nearest_sq_groups(&c.queries, c.candidates, shared, &mut g)
            });
            report("   one update's batch, k-d tree, one search per state", &tg);
            let ts = time(0, 3, || scan.nearest_sq_batch(&c.queries, &mut b));
            report("   one update's batch, scan", &ts);
            let within = b.iter().filter(|d2| d2.sqrt() <= c.epsilon).count();
            println!(
                "   queries within epsilon {} of a covering point: {within} of {nq}",
                c.epsilon
            );
            if let Some(u) = &mut c.update {
                // The update's own call: every candidate's value and the argmax of each
                // state (the default hook), against DOIE's bounded search of the best.
                use doie::explore::{Candidates, Phase};
                let k = c.candidates;
                let cands = Candidates {
                    n: u.n,
                    k,
                    obs_dim: u.obs,
                    act_dim: c.act,
                    states: &u.states,
                    actions: &u.actions,
                    keys: None,
                };
                let (mut qa, mut qb) = (u.q.clone(), u.q.clone());
                let (mut all, mut bounded) = (vec![(0, 0f32); u.n], vec![(0, 0f32); u.n]);
                let tv = time(1, 7, || {
                    qa.copy_from_slice(&u.q);
                    u.explorer
                        .optimistic_values(Phase::Bootstrap, &cands, &mut qa);
                    doie::explore::argmax_rows(&qa, k, &mut all);
                });
                report("   the update's call: every candidate's value, argmax", &tv);
                let tb = time(1, 7, || {
                    qb.copy_from_slice(&u.q);
                    u.explorer
                        .optimistic_argmax(Phase::Bootstrap, &cands, &mut qb, &mut bounded);
                });
                report("   the update's call: the best candidates, bounded", &tb);
                let same = all
                    .iter()
                    .zip(&bounded)
                    .all(|(a, b)| a.0 == b.0 && a.1.to_bits() == b.1.to_bits());
                assert!(same, "the bounded best candidates differ");
                bounded_secs = Some((tv.median, tb.median));
                // Whole updates of the checkpoint's agent on the recorded batch: plain,
                // and with the explorer (is a DOIE update its plain update plus the call?).
                let agent = u.trainer.agent_mut();
                // The plain update and the bounded call in alternating blocks: their
                // ratio on this host whatever its speed does meanwhile.
                let explorer = &mut u.explorer;
                let pr = paired(
                    5,
                    3,
                    || {
                        agent.update(&u.batch, &mut doie::explore::none::NoExplorer);
                    },
                    || {
                        qb.copy_from_slice(&u.q);
                        explorer.optimistic_argmax(Phase::Bootstrap, &cands, &mut qb, &mut bounded);
                    },
                );
                let tp = pr.a;
                report_paired(
                    "   the checkpoint agent's update, plain",
                    "   the update's call: the best candidates, bounded (again)",
                    &pr,
                );
                let tz = time(1, 15, || {
                    u.fresh
                        .update(&u.batch, &mut doie::explore::none::NoExplorer);
                });
                report("   a fresh agent's update on that batch, plain", &tz);
                let tf = time(1, 15, || {
                    agent.update(&u.batch, u.explorer.as_mut());
                });
                report("   the checkpoint agent's update, with the explorer", &tf);
                println!(
                    "   with the explorer - plain: {} (the bounded call alone: {})",
                    human(tf.median - tp.median),
                    human(tb.median)
                );
                let h = report_hinted(u, k, c.act);
                let hinted = h.lists.b;
                hinted_secs = Some(hinted.median);
            }
            let same = |x: &[f32]| x.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits());
            assert!(same(&a) && same(&g), "tree and scan differ");
            // The faster search again on two threads (the batch cut in two parts).
            doie::nn::parallel::set_threads(2);
            let mut two = vec![0f32; nq];
            let t2 = if tg.median < tt.median {
                time(1, 7, || {
                    tree.nearest_sq_groups(&c.queries, c.candidates, shared, &mut two)
                })
            } else {
                time(1, 7, || tree.nearest_sq_batch(&c.queries, &mut two))
            };
            doie::nn::parallel::set_threads(1);
            assert!(same(&two), "two threads differ from the scan");
            report("   the faster tree search on two threads", &t2);
            // The module as an update calls it: `auto` picks among the two tree
            // searches and the scan by timing (100 calls to settle first).
            let mut kn = Knownness::from_parts(shared, c.act, Kernel::Polynomial, 1.0, 0, cover);
            let (states, actions) = split_candidates(&c.queries, c.dim, shared, c.candidates);
            let n_states = nq / c.candidates.max(1);
            let mut k_out = vec![0f32; nq];
            for _ in 0..100 {
                kn.knownness_candidates(n_states, c.candidates, &states, &actions, &mut k_out);
            }
            let ta = time(1, 7, || {
                kn.knownness_candidates(n_states, c.candidates, &states, &actions, &mut k_out)
            });
            // The module's answers are the kernel of the scan's distances (epsilon 0).
            let want = |d2: f32| Kernel::Polynomial.eval(d2.sqrt().max(0.0), 1.0).to_bits();
            assert!(
                k_out.iter().zip(&b).all(|(k, &d2)| k.to_bits() == want(d2)),
                "the module's knownness differs from the scan's"
            );
            // Calls 101 to 108 include no re-timing of a slower search; the time includes
            // the module's scaling and kernel.
            report(
                "   knownness of the batch, auto's steady choice (module call)",
                &ta,
            );
            let up = update_time(c.dim - c.act, c.act, c.candidates);
            report("   one plain RBFDQN update at these shapes", &up);
            let fastest = tt.median.min(tg.median).min(ts.median);
            println!(
                "   scan / tree: {:.1}x; scan / grouped tree: {:.1}x; fastest search / update: {:.2}; auto's choice / update: {:.2}",
                ts.median / tt.median.max(1e-12),
                ts.median / tg.median.max(1e-12),
                fastest / up.median.max(1e-12),
                ta.median / up.median.max(1e-12)
            );
            if let Some((all, bounded)) = bounded_secs {
                println!(
                    "   the update's explorer call / update: every value {:.2}, bounded best {:.2}, hinted {:.2}\n",
                    all / up.median.max(1e-12),
                    bounded / up.median.max(1e-12),
                    hinted_secs.unwrap_or(f64::NAN) / up.median.max(1e-12)
                );
            }
            if let Ok(dir) = std::env::var("DOIE_BENCH_DUMP") {
                dump(Path::new(&dir), &c, &b);
            }
        }
    }
}
