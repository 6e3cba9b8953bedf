//! `quadvtc`: the command line of the quadvtc stack ([`cli`] declares it; each command's body is
//! a file of its own).
//!
//! Paper units at this edge: millimetres and degrees in, millimetres and degrees out. Inside, SI.

mod bench;
mod bench_against;
mod bench_bridge;
mod bench_engines;
mod bench_grouping;
mod bench_record;
mod bench_runs;
mod cli;
mod in_process;
mod ipc_bench;
mod launch_file;
mod leg_cmd;
mod param_cmd;
mod plot;
mod processes;
mod push_cmd;
mod remote;
mod replay_cmd;
mod report;
mod request;
mod robot_cmd;
mod robustness_cmd;
mod run;
mod run_cmd;
mod sim_clock;
mod soak;
mod steer;
mod summary;
mod targets_cmd;
mod timer_floor;
mod tune_cmd;
mod workspace_cmd;

use anyhow::Result;
use clap::Parser;
use cli::{check_package_paths, load_robot, BridgeAction, Cli, Command, ParamAction, RemoteAction};
use leg_cmd::Unreachable;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = Cli::parse();
    if matches!(cli.command, Command::Fk { .. } | Command::Ik { .. } | Command::Robot { .. }) {
        // Commands that only print: `quadvtc robot | head` ends quietly, as `cat` would, instead of
        // panicking on the closed pipe. The others keep Rust's default, a write error.
        // SAFETY: restoring the default disposition of one signal, before any thread starts.
        unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    }
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if let Some(Unreachable(reason)) = e.downcast_ref::<Unreachable>() {
                eprintln!("unreachable: {reason}");
                return ExitCode::from(2);
            }
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Fk { deg, leg, robot } => leg_cmd::fk(&deg, &leg, &robot),
        Command::Ik { mm, leg, robot } => leg_cmd::ik(&mm, &leg, &robot),
        Command::Workspace { samples, seed, out, leg, config, urdf, packages } => {
            workspace_cmd::workspace(samples, seed, &out, leg, config, urdf, &packages)
        }
        Command::Send { run, command } => {
            steer::send(run.as_deref(), command.request(), command.for_s, command.rate_hz)
        }
        Command::Teleop { run, connect: None, .. } => steer::teleop_local(run.as_deref()),
        Command::Teleop { run, connect: Some(endpoint), identity } => {
            let mut link =
                remote::RemoteLink::connect(&endpoint, run.as_deref(), &remote::identity(identity.as_deref())?)?;
            steer::teleop(&mut link, steer::DEFAULT_INCREMENTS)
        }
        Command::Remote { connect, run, identity, action: RemoteAction::Echo { topic, count } } => {
            remote::echo(&connect, run.as_deref(), &remote::identity(identity.as_deref())?, &topic, count)
        }
        Command::Remote { connect, run, identity, action: RemoteAction::Send { command } } => remote::send(
            &connect,
            run.as_deref(),
            &remote::identity(identity.as_deref())?,
            command.request(),
            command.for_s,
            command.rate_hz,
        ),
        Command::Bridge { action: BridgeAction::Keys { out, peer, host, auth, days } } => {
            let peers = peer.iter().map(|p| quadvtc_bridge::keys::parse_peer(p)).collect::<Result<Vec<_>>>()?;
            let made = quadvtc_bridge::keys::make_keys(&quadvtc_bridge::keys::KeysRequest {
                out: out.clone(),
                peers,
                hosts: host,
                auth,
                days,
            })?;
            println!("wrote {}: the CA (keep {} off the robot)", out.display(), out.join("ca.key").display());
            println!(
                "  {}  -> the robot: quadvtc run --clock realtime --bridge quic/0.0.0.0:7447 --bridge-config {}",
                made.bridge_dir.display(),
                made.bridge_dir.join("bridge.toml").display()
            );
            for dir in &made.peer_dirs {
                println!(
                    "  {}  -> that peer: quadvtc remote --connect quic/ROBOT:7447 --identity {} echo estimate",
                    dir.display(),
                    dir.display()
                );
            }
            Ok(())
        }
        Command::Replay { run_dir, out, config, from, controller } => {
            let summary =
                replay_cmd::replay(&replay_cmd::ReplayRequest { run_dir, out: out.clone(), config, from, controller })?;
            println!("{}", summary["summary"].as_str().unwrap_or_default());
            println!("wrote {} (replay.json, replay.rrd, record/)", out.display());
            Ok(())
        }
        Command::Param { action, run } => match action {
            ParamAction::List => param_cmd::list(run.as_deref()),
            ParamAction::Get { key } => param_cmd::get(run.as_deref(), &key),
            ParamAction::Set { key, value } => param_cmd::set(run.as_deref(), &key, &value),
        },
        Command::Robot { robot } => robot_cmd::describe(&load_robot(robot.urdf.as_deref(), &robot.packages)?),
        Command::Report { out, launch, robot } => report::report(&out, &robot.request(launch)),
        Command::Bench { only, realtime_duration, repeats, duration, hop_rounds, out, launch, against, robot } => {
            let against = against.as_deref().map(bench_against::Earlier::read).transpose()?;
            let plan = bench::BenchPlan { which: only, repeats, duration, realtime_duration, hop_rounds, against };
            bench::bench(&robot.request(launch), &out, &plan)
        }
        Command::Robustness { merge: None, args, robot } if args.targets => {
            let request = robot.request(args.launch.clone());
            let phases = if args.all_phases { quadvtc_shared::run::robustness::PUSH_PHASES } else { 1 };
            targets_cmd::at_targets(&request, &robustness_cmd::plan(args), phases)
        }
        Command::Robustness { merge, args, robot } => {
            let request = robot.request(args.launch.clone());
            robustness_cmd::main(merge, args, &request)
        }
        Command::Push(args) => push_cmd::push(&args),
        Command::Soak { minutes, out, viewer, launch, hog, robot } => {
            if soak::soak(&robot.request(launch), minutes, &out, &viewer, hog)? {
                Ok(())
            } else {
                anyhow::bail!("the soak failed a criterion; see {}", out.join("soak.md").display())
            }
        }
        Command::IpcPeer { transport, size, count, run_id, socket, cpu } => {
            let socket = if socket.is_empty() { ipc_bench::default_socket().display().to_string() } else { socket };
            ipc_bench::peer(&transport, size, count, &run_id, &socket, cpu)
        }
        Command::Init { urdf, out, packages, tune: false, .. } => {
            check_package_paths(&packages.dirs)?;
            robot_cmd::init(&urdf, &out, &packages.dirs)
        }
        Command::Init { urdf, out, packages, tune: true, search } => {
            check_package_paths(&packages.dirs)?;
            tune_cmd::init(&urdf, &out, &packages.dirs, &search)
        }
        Command::Tune { urdf, packages, engine, search, out } => {
            check_package_paths(&packages.dirs)?;
            let urdf = urdf.unwrap_or_else(|| cli::default_asset("assets/quadvtc.urdf"));
            let target = tune_cmd::TuneTarget { urdf: &urdf, package_paths: &packages.dirs, engine };
            tune_cmd::main(&target, &search, &out)
        }
        Command::Run {
            launch,
            controller,
            robot,
            clock,
            duration,
            out,
            compare,
            viewer,
            in_process,
            bridge,
            bridge_config,
            insecure,
            no_record,
            handoff,
        } => {
            let record = no_record.then_some(false);
            let request = run::RunRequest {
                handoff,
                controller,
                clock,
                duration,
                out,
                viewer,
                bridge,
                bridge_config,
                insecure,
                record,
                ..robot.request(launch)
            };
            run_cmd::run_command(&request, compare, in_process)
        }
    }
}
