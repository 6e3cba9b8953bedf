//! Steering a running stack from this host: `quadvtc send` (one command, or one held for a
//! while) and `quadvtc teleop` (the keyboard). Both join the run's iceoryx2 as one more node and
//! publish on `quadvtc/velocity_command`; the planner follows the newest command and stands the
//! robot when none has come for `command.timeout_s`, which is how a teleop that quits or is
//! killed stops the robot.

use anyhow::{anyhow, bail, Context, Result};
use quadvtc_ipc::{live_runs, open_node, run_dir_of, Inbox, Ipc, Outbox};
use quadvtc_shared::config::Config;
use quadvtc_shared::control::command::{BodyVelocity, Request};
use quadvtc_shared::data::messages::{Estimate, Setpoint, VelocityCommand};
use std::time::{Duration, Instant};

/// The run to join: `run` if given (it must be running), else the newest running one.
pub fn find_run(run: Option<&str>) -> Result<String> {
    let live = live_runs();
    match run {
        Some(id) if live.iter().any(|r| r == id) => Ok(id.to_string()),
        Some(id) => bail!(
            "run {id} is not running (running: {})",
            if live.is_empty() { "none".to_string() } else { live.join(", ") }
        ),
        None => live
            .into_iter()
            .next()
            .ok_or_else(|| anyhow!("no running stack: start one, e.g. `quadvtc run --clock realtime --duration 600`")),
    }
}

/// A node in a running stack that publishes velocity commands.
pub struct CommandSender {
    // The outbox's ports belong to the node: dropped first.
    outbox: Outbox<VelocityCommand>,
    node: iceoryx2::node::Node<Ipc>,
}

impl CommandSender {
    pub fn join(run_id: &str, name: &str) -> Result<Self> {
        let node = open_node(run_id, name)?;
        let outbox = Outbox::<VelocityCommand>::open(&node)?;
        Ok(CommandSender { outbox, node })
    }

    pub fn send(&mut self, request: Request) -> Result<()> {
        let command = VelocityCommand::from_request(request);
        self.outbox.send(command, 0, 0.0).map(drop)
    }

    pub fn node(&self) -> &iceoryx2::node::Node<Ipc> {
        &self.node
    }
}

/// Send `request` with `send` once, or every `1/rate_hz` s for `for_s` s (the planner's
/// timeout then stands the robot, unless another command comes); the number sent and the time
/// taken, s.
pub fn hold(
    request: Request,
    for_s: f64,
    rate_hz: f64,
    mut send: impl FnMut(Request) -> Result<()>,
) -> Result<(u64, f64)> {
    if !(for_s.is_finite() && for_s >= 0.0) {
        bail!("--for-s {for_s}: must be 0 (send once) or more seconds");
    }
    if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 1000.0) {
        bail!("--rate-hz {rate_hz}: outside the allowed range (0, 1000]");
    }
    let (start, period) = (Instant::now(), Duration::from_secs_f64(1.0 / rate_hz));
    let mut sent = 0u64;
    loop {
        send(request)?;
        sent += 1;
        if start.elapsed().as_secs_f64() + period.as_secs_f64() > for_s {
            break;
        }
        std::thread::sleep(period);
    }
    Ok((sent, start.elapsed().as_secs_f64()))
}

/// `quadvtc send`: [`hold`] `request` on this host's running stack.
pub fn send(run: Option<&str>, request: Request, for_s: f64, rate_hz: f64) -> Result<()> {
    let run_id = find_run(run)?;
    let mut sender = CommandSender::join(&run_id, "send")?;
    // Give the planner's subscriber a moment to see this new publisher: a sample sent before the
    // connection is made is not delivered (history 0).
    std::thread::sleep(Duration::from_millis(100));
    let (sent, took) = hold(request, for_s, rate_hz, |r| sender.send(r))?;
    eprintln!("quadvtc send: {sent} command(s) to run {run_id} over {took:.1} s");
    Ok(())
}

/// Key increments when the run's robot is not known (a stack on another host): m/s, rad/s.
pub const DEFAULT_INCREMENTS: (f64, f64) = (0.02, 0.08726646259971647);

/// Keyboard increments for a run: a fifth of the fastest forward speed and yaw rate the run's
/// robot can step (from its config), or [`DEFAULT_INCREMENTS`] when the run's files are not found.
fn increments(run_id: &str) -> (f64, f64) {
    let limits = || -> Option<(f64, f64)> {
        let config = Config::load(&run_dir_of(run_id)?.join("config.toml")).ok()?;
        let robot = config.load_robot().ok()?;
        let stance = quadvtc_shared::paper::posture::NominalStance::below_hips(&robot, config.body_height);
        Some(quadvtc_shared::nodes::planner::step_limits(&config, &robot, &stance).fastest())
    };
    match limits() {
        Some((vx, yaw)) if vx > 0.0 && yaw > 0.0 => (vx / 5.0, yaw / 5.0),
        _ => DEFAULT_INCREMENTS,
    }
}

/// What the teleop asks for, changed by keys.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeleopState {
    pub velocity: BodyVelocity,
    pub stand: bool,
    pub quit: bool,
}

/// The key map: arrows or W/S change vx, arrows or A/D the yaw rate, Q/E vy; space stands,
/// X trots in place (zero velocity), Esc or Ctrl-C quits.
pub fn on_key(state: &mut TeleopState, key: crossterm::event::KeyEvent, step: (f64, f64)) {
    use crossterm::event::{KeyCode, KeyModifiers};
    let (dv, dw) = step;
    let mut walk = |f: &mut dyn FnMut(&mut BodyVelocity)| {
        if state.stand {
            state.velocity = BodyVelocity::ZERO;
            state.stand = false;
        }
        f(&mut state.velocity);
    };
    match key.code {
        KeyCode::Up | KeyCode::Char('w') | KeyCode::Char('W') => walk(&mut |v| v.vx += dv),
        KeyCode::Down | KeyCode::Char('s') | KeyCode::Char('S') => walk(&mut |v| v.vx -= dv),
        KeyCode::Left | KeyCode::Char('a') | KeyCode::Char('A') => walk(&mut |v| v.yaw_rate += dw),
        KeyCode::Right | KeyCode::Char('d') | KeyCode::Char('D') => walk(&mut |v| v.yaw_rate -= dw),
        KeyCode::Char('q') | KeyCode::Char('Q') => walk(&mut |v| v.vy += dv),
        KeyCode::Char('e') | KeyCode::Char('E') => walk(&mut |v| v.vy -= dv),
        KeyCode::Char('x') | KeyCode::Char('X') => walk(&mut |v| *v = BodyVelocity::ZERO),
        KeyCode::Char(' ') => {
            state.stand = true;
            state.velocity = BodyVelocity::ZERO;
        }
        KeyCode::Esc => state.quit = true,
        KeyCode::Char('c') if key.modifiers.contains(KeyModifiers::CONTROL) => state.quit = true,
        _ => {}
    }
}

/// Leaves raw mode and the alternate screen however the teleop ends.
struct Terminal;

impl Terminal {
    fn enter() -> Result<Terminal> {
        crossterm::terminal::enable_raw_mode().context("teleop needs a terminal (raw mode)")?;
        crossterm::execute!(std::io::stdout(), crossterm::terminal::EnterAlternateScreen, crossterm::cursor::Hide)?;
        Ok(Terminal)
    }
}

impl Drop for Terminal {
    fn drop(&mut self) {
        let _ =
            crossterm::execute!(std::io::stdout(), crossterm::cursor::Show, crossterm::terminal::LeaveAlternateScreen);
        let _ = crossterm::terminal::disable_raw_mode();
    }
}

/// Where a teleop reads the stack and sends its commands: this host's iceoryx2, or the network
/// through a stack's bridge.
pub trait TeleopLink {
    fn run_id(&self) -> &str;
    fn send(&mut self, request: Request) -> Result<()>;
    /// The newest estimate and set-point since the last call, if any came.
    fn poll(&mut self) -> Result<(Option<Estimate>, Option<Setpoint>)>;
    /// Whether the stack is still there (after it has been seen).
    fn stack_gone(&self) -> bool;
}

/// A running stack on this host.
pub struct LocalLink {
    run_id: String,
    estimate_in: Inbox<Estimate>,
    setpoint_in: Inbox<Setpoint>,
    sender: CommandSender,
    seen: bool,
}

impl LocalLink {
    pub fn join(run: Option<&str>) -> Result<Self> {
        let run_id = find_run(run)?;
        let sender = CommandSender::join(&run_id, "teleop")?;
        let estimate_in = Inbox::<Estimate>::open_polled(sender.node())?;
        let setpoint_in = Inbox::<Setpoint>::open_polled(sender.node())?;
        Ok(LocalLink { run_id, estimate_in, setpoint_in, sender, seen: false })
    }
}

impl TeleopLink for LocalLink {
    fn run_id(&self) -> &str {
        &self.run_id
    }

    fn send(&mut self, request: Request) -> Result<()> {
        self.sender.send(request)
    }

    fn poll(&mut self) -> Result<(Option<Estimate>, Option<Setpoint>)> {
        let (mut estimates, mut setpoints) = (Vec::new(), Vec::new());
        self.estimate_in.receive_all(&mut estimates)?;
        self.setpoint_in.receive_all(&mut setpoints)?;
        self.seen |= !estimates.is_empty();
        Ok((estimates.last().copied(), setpoints.last().copied()))
    }

    fn stack_gone(&self) -> bool {
        self.seen && self.estimate_in.publishers() == 0
    }
}

/// `quadvtc teleop`: drive a running stack from the keyboard, over `link`; `step` is the key
/// increments (m/s, rad/s).
pub fn teleop(link: &mut dyn TeleopLink, step: (f64, f64)) -> Result<()> {
    use crossterm::event::{poll, read, Event, KeyEventKind};
    use std::io::Write;
    let run_id = link.run_id().to_string();
    let _terminal = Terminal::enter()?;
    // Until a key is pressed the teleop sends nothing: the stack goes on with what it does.
    let mut state = TeleopState { velocity: BodyVelocity::ZERO, stand: false, quit: false };
    let mut driving = false;
    let (mut estimate, mut setpoint) = (None::<Estimate>, None::<Setpoint>);
    let mut last_sent = Instant::now() - Duration::from_secs(1);
    let mut out = std::io::stdout();
    while !state.quit {
        if poll(Duration::from_millis(20))? {
            if let Event::Key(key) = read()? {
                if key.kind != KeyEventKind::Release {
                    on_key(&mut state, key, step);
                    driving = true;
                    last_sent = Instant::now() - Duration::from_secs(1);
                }
            }
        }
        if state.quit {
            break;
        }
        if driving && last_sent.elapsed() >= Duration::from_millis(100) {
            link.send(if state.stand { Request::Stand } else { Request::Walk(state.velocity) })?;
            last_sent = Instant::now();
        }
        let (e, p) = link.poll()?;
        estimate = e.or(estimate);
        setpoint = p.or(setpoint);
        if link.stack_gone() {
            break;
        }
        let lines = screen(&run_id, &state, driving, step, estimate.as_ref(), setpoint.as_ref());
        crossterm::queue!(
            out,
            crossterm::cursor::MoveTo(0, 0),
            crossterm::terminal::Clear(crossterm::terminal::ClearType::All)
        )?;
        for (row, line) in lines.iter().enumerate() {
            crossterm::queue!(out, crossterm::cursor::MoveTo(0, row as u16), crossterm::style::Print(line))?;
        }
        out.flush()?;
    }
    drop(_terminal);
    eprintln!("quadvtc teleop: left run {run_id}; the robot stands once the planner's command timeout passes");
    Ok(())
}

/// `quadvtc teleop` on this host.
pub fn teleop_local(run: Option<&str>) -> Result<()> {
    let mut link = LocalLink::join(run)?;
    let step = increments(link.run_id());
    teleop(&mut link, step)
}

/// The teleop's screen, one string per line.
fn screen(
    run_id: &str,
    state: &TeleopState,
    driving: bool,
    step: (f64, f64),
    estimate: Option<&Estimate>,
    setpoint: Option<&Setpoint>,
) -> Vec<String> {
    let mut lines = vec![
        format!("quadvtc teleop: run {run_id}"),
        format!(
            "  up/down or W/S: forward speed ±{:.3} m/s   left/right or A/D: turn ±{:.1} deg/s   Q/E: sideways",
            step.0,
            step.1.to_degrees()
        ),
        "  space: stand   X: trot in place   Esc or Ctrl-C: quit (the robot stands after the command timeout)"
            .to_string(),
        String::new(),
    ];
    lines.push(match (driving, state.stand) {
        (false, _) => "command    none sent yet (press a key to take over)".to_string(),
        (true, true) => "command    stand".to_string(),
        (true, false) => format!(
            "command    vx {:+.3} m/s   vy {:+.3} m/s   yaw rate {:+.1} deg/s",
            state.velocity.vx,
            state.velocity.vy,
            state.velocity.yaw_rate.to_degrees()
        ),
    });
    match setpoint {
        Some(p) => lines.push(format!(
            "planner    vx {:+.3} m/s   vy {:+.3} m/s   yaw rate {:+.1} deg/s   heading {:+.1} deg   {}{}",
            p.body_velocity[0],
            p.body_velocity[1],
            p.body_velocity[2].to_degrees(),
            p.heading.to_degrees(),
            if quadvtc_shared::data::messages::Mode::from_wire(p.mode) == quadvtc_shared::data::messages::Mode::Walk {
                "walking"
            } else {
                "standing"
            },
            if p.command_clamped != 0 { "   (clamped to what the legs reach)" } else { "" },
        )),
        None => lines.push("planner    no set-point seen yet".to_string()),
    }
    match estimate {
        Some(e) => {
            let yaw = e.roll_pitch_yaw[2];
            let (vx, vy) = (
                yaw.cos() * e.body_velocity[0] + yaw.sin() * e.body_velocity[1],
                -yaw.sin() * e.body_velocity[0] + yaw.cos() * e.body_velocity[1],
            );
            lines.push(format!(
                "estimate   vx {vx:+.3} m/s   vy {vy:+.3} m/s   roll {:+.2} deg   pitch {:+.2} deg   yaw {:+.1} deg   height {:.1} mm   t = {:.1} s",
                e.roll_pitch_yaw[0].to_degrees(),
                e.roll_pitch_yaw[1].to_degrees(),
                yaw.to_degrees(),
                e.body_height * 1e3,
                e.header.sim_time,
            ));
        }
        None => lines.push("estimate   none seen yet".to_string()),
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;
    use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};

    #[test]
    fn keys_change_the_command_and_space_stands() {
        let mut s = TeleopState { velocity: BodyVelocity::ZERO, stand: false, quit: false };
        let key = |c| KeyEvent::new(c, KeyModifiers::NONE);
        let step = (0.02, 0.1);
        on_key(&mut s, key(KeyCode::Up), step);
        on_key(&mut s, key(KeyCode::Char('w')), step);
        on_key(&mut s, key(KeyCode::Left), step);
        on_key(&mut s, key(KeyCode::Char('e')), step);
        assert_eq!(s.velocity, BodyVelocity { vx: 0.04, vy: -0.02, yaw_rate: 0.1 });
        on_key(&mut s, key(KeyCode::Char(' ')), step);
        assert!(s.stand && s.velocity == BodyVelocity::ZERO);
        on_key(&mut s, key(KeyCode::Down), step);
        assert!(
            !s.stand && s.velocity == BodyVelocity { vx: -0.02, ..BodyVelocity::ZERO },
            "a key after a stand walks from zero"
        );
        on_key(&mut s, KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL), step);
        assert!(s.quit);
    }
}
