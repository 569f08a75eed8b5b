//! The `doie` command-line tool: argument definitions and dispatch to the library.
//! Logs go to stderr, data to files (or stdout for `rollout`, `knownness`, `report`).

use anyhow::{Context, Result};
use clap::Parser;
use doie::choice::Choice as _;
use doie::experiment::knownness_command::{inspect_to_csv, InspectSource};
use doie::experiment::reproduce::{self, Figure, ReproduceRequest};
use doie::experiment::rollout::{rollout, RolloutRequest};
use doie::experiment::sweep::{self, SweepRequest};
use doie::experiment::{interrupt, listing, train_command, SettingsRequest, TrainRequest};
use doie::plot::paper::FigureOptions;
use doie::plot::{draw_folder, CurveStyle, PlotOptions};
use doie::report::{claims::claims_text, report_text};
use doie::results;
use std::io::Write;

mod cli;
use cli::{Cli, Command, ResultsCommand};

fn main() {
    doie::console::guard_standard_fds();
    let command = Cli::parse().command;
    if matches!(
        command,
        Command::Train(_) | Command::Sweep(_) | Command::Reproduce(_)
    ) {
        interrupt::install();
    }
    if let Err(e) = dispatch(command) {
        // A reader that went away (`doie report | head`) is no failure of ours.
        if doie::console::is_broken_pipe(e.as_ref()) {
            std::process::exit(interrupt::requested().map_or(0, |s| 128 + s));
        }
        let _ = writeln!(std::io::stderr(), "error: {e:#}");
        // Stopped by a signal: the shell's convention, 128 + the signal.
        std::process::exit(interrupt::requested().map_or(2, |s| 128 + s));
    }
}

fn dispatch(command: Command) -> Result<()> {
    // Logs never fail a command: a closed or full stderr loses them, nothing else.
    let mut log = doie::console::Lenient(std::io::stderr());
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    match command {
        Command::Train(a) => {
            let req = TrainRequest {
                settings: SettingsRequest {
                    task: a.task,
                    method: a.method,
                    agent: a.c.agent,
                    profile: a.c.profile,
                    config: a.config,
                    seed: a.seed,
                    episodes: a.c.episodes,
                    overrides: a.c.set,
                },
                out: a.c.out,
                force: a.force,
                quiet: a.quiet,
                resume: a.resume,
            };
            let path = train_command(&req, &mut log).map_err(|e| anyhow::anyhow!(e))?;
            writeln!(out, "{}", path.display())?;
        }
        Command::Presets {
            task,
            method,
            profile,
            agent,
        } => write!(out, "{}", listing::presets(task, method, agent, profile)?)?,
        Command::Rollout(a) => {
            let req = RolloutRequest::new(a.task, a.actions, a.start, a.seed, a.set);
            rollout(&req, &mut out, &mut log)?;
        }
        Command::Sweep(a) => {
            let exe = std::env::current_exe().context("locating the doie binary")?;
            let req = SweepRequest {
                tasks: a.task,
                methods: a.method,
                seeds: a.seeds,
                jobs: a.jobs as usize,
                agent: a.c.agent,
                out: a.c.out,
                episodes: a.c.episodes,
                profile: a.c.profile,
                overrides: a.c.set,
                slurm: a.s.slurm,
                slurm_time: a.s.slurm_time,
                slurm_mem: a.s.slurm_mem,
            };
            sweep::execute(&req, &exe, &mut log)?;
        }
        Command::Reproduce(a) => {
            let exe = std::env::current_exe().context("locating the doie binary")?;
            let req = ReproduceRequest {
                figure: Figure::parse_choice(&a.figure)?,
                scale: a.scale,
                jobs: a.jobs as usize,
                out: a.out,
                profile: a.profile,
                slurm: a.s.slurm,
                slurm_time: a.s.slurm_time,
                slurm_mem: a.s.slurm_mem,
                plan_only: a.plan_only,
            };
            reproduce::execute(&req, &exe, &mut log, &mut out).map_err(|e| anyhow::anyhow!(e))?;
        }
        Command::Report(a) => {
            let (text, skipped) = if a.claims {
                claims_text(&a.runs)?
            } else {
                report_text(&a.runs, a.column.as_deref(), a.every as usize)?
            };
            skipped.iter().for_each(|e| {
                let _ = writeln!(log, "{}", e.log_line());
            });
            write!(out, "{text}")?;
        }
        Command::Knownness(a) => {
            let (p, e) = (a.points, a.epsilon);
            let source = InspectSource::from_flags(a.run, p, a.d0, e, a.scale, a.kernel)?;
            write!(out, "{}", inspect_to_csv(&source, &a.queries)?)?;
        }
        Command::Values(a) => {
            let req = doie::experiment::value_map::ValuesRequest {
                run: a.run,
                out: a.out,
                cells: a.cells,
                arrows_every: a.arrows_every,
            };
            for p in doie::experiment::value_map::execute(&req)? {
                writeln!(out, "{}", p.display())?;
            }
        }
        Command::Results(ResultsCommand::Add(a)) => {
            let opts = results::AddOptions {
                root: a.to,
                visited_rows: a.visited_rows,
                commit: a.commit,
                machine: a.machine,
                replace: a.replace,
            };
            // Every run is tried; the ones refused are named, and the command fails.
            let mut failed = 0;
            for dir in &a.runs {
                match results::add(dir, &opts) {
                    Ok(added) => writeln!(out, "{}", added.line())?,
                    Err(e) => {
                        failed += 1;
                        let _ = writeln!(log, "error: {e}");
                    }
                }
            }
            if failed > 0 {
                anyhow::bail!("{failed} of {} runs were not added (above)", a.runs.len());
            }
        }
        Command::Results(ResultsCommand::Page(a)) => {
            let shown = a.results.display().to_string();
            let wrote = results::page::write_page(&a.results, &shown, &a.out, a.check)?;
            let state = if wrote { "written" } else { "up to date" };
            writeln!(out, "{}: {state}", a.out.display())?;
        }
        Command::Plot(a) if a.figure.is_some() => {
            let f = Figure::parse_choice(&a.figure.unwrap_or_default())?;
            let opts = FigureOptions {
                caption: a.caption,
                style: CurveStyle {
                    smooth: a.smooth,
                    seeds: a.seeds,
                },
                cumulative: a.cumulative,
            };
            for p in doie::plot::paper::draw_with(f, &a.runs, &opts, &a.out)? {
                writeln!(out, "{}", p.display())?;
            }
        }
        Command::Plot(a) => {
            let opts = PlotOptions {
                out: a.out,
                smooth: a.smooth,
                seeds: a.seeds,
                cumulative: a.cumulative,
            };
            let (written, skipped) = draw_folder(&a.runs, &opts)?;
            skipped.iter().for_each(|e| {
                let _ = writeln!(log, "{}", e.log_line());
            });
            for p in written {
                writeln!(out, "{}", p.display())?;
            }
        }
    }
    out.flush()?;
    Ok(())
}
