//! The live view of `hopper tap` (ratatui): what it keeps of the streams ([`Model`]) and how it
//! draws them ([`draw`]). The model holds the last [`HISTORY`] state samples, the apex target
//! each stance was planned to (the touchdown sample's `apex_target_m`), the last apexes and
//! faults, the last stats message and the planner's last model estimate.

use super::{Ports, Received, drain};
use crate::cli_error::CliError;
use crate::diag::{ipc, json};
use ipc_types::{
    BeliefSource, Event, EventKind, FaultReason, ModelEstimate, ModelResetReason, Phase,
    StateSample, Stats, state_flags,
};
use ratatui::Frame;
use ratatui::crossterm::event::{self, KeyCode, KeyEventKind, KeyModifiers};
use ratatui::layout::{Constraint, Direction, Layout, Rect};
use ratatui::style::{Color, Style};
use ratatui::text::Line;
use ratatui::widgets::{BarChart, Block, Borders, Paragraph, Sparkline};
use std::collections::{BTreeMap, VecDeque};
use std::time::{Duration, Instant};

/// State samples kept for the sparklines (4 s at 1 kHz).
pub const HISTORY: usize = 4096;
/// Cycles per sparkline column.
const CYCLES_PER_COLUMN: usize = 10;
const APEXES_SHOWN: usize = 8;
const FAULTS_SHOWN: usize = 6;

#[derive(Debug, Default)]
pub struct Model {
    pub states: VecDeque<StateSample>,
    /// Apex target per stance id (from its touchdown sample).
    targets: BTreeMap<u64, f64>,
    /// (stance id, target, achieved).
    pub apexes: VecDeque<(u64, Option<f64>, f64)>,
    pub faults: VecDeque<String>,
    pub stats: Option<Box<Stats>>,
    /// hopper-planner's last estimate of the actuator (hopper/model).
    pub model: Option<ModelEstimate>,
    /// Cycles missing in the received stream (the tap fell behind, or attached late).
    pub lost: u64,
    pub refused: u64,
}

impl Model {
    pub fn take(&mut self, r: Received) {
        match r {
            Received::State(s) => self.on_state(s),
            Received::Event(e) => self.on_event(&e),
            Received::Stats(s) => self.stats = Some(s),
            Received::Model(e) => self.model = Some(e),
        }
    }

    /// The planner's estimate of γ, b1, f1, k with their standard deviations (the confidence), and
    /// a second line with its counts.
    pub fn model_lines(&self) -> [String; 2] {
        let Some(e) = self.model.as_ref() else {
            return [
                "model: no estimate yet (hopper/model, after each hop)".into(),
                String::new(),
            ];
        };
        let source = match BeliefSource::from_code(e.source) {
            Ok(BeliefSource::SavedFile) => "from the saved file",
            _ => "from the config",
        };
        let reset = match ModelResetReason::from_code(e.reset_reason) {
            Ok(ModelResetReason::OutOfBounds) => format!(
                ", last: {} out of bounds at {:.3}",
                control::identify::PARAM_NAMES
                    .get(e.reset_param as usize)
                    .unwrap_or(&"?"),
                e.reset_value
            ),
            Ok(ModelResetReason::Covariance) => ", last: covariance".into(),
            _ => String::new(),
        };
        [
            format!(
                "model {} ({source}): γ {:.3} ± {:.3} N/A  b1 {:.3} ± {:.3} N·s/m  f1 {:.3} ± {:.3} N  \
                 k {:.1} ± {:.1} N/m",
                if e.identifying == 1 {
                    "identifying"
                } else {
                    "fixed"
                },
                e.gamma_n_per_a,
                e.gamma_std_n_per_a,
                e.b1_n_s_per_m,
                e.b1_std_n_s_per_m,
                e.f1_n,
                e.f1_std_n,
                e.k_n_per_m,
                e.k_std_n_per_m,
            ),
            format!(
                "      hops {}  samples {} used {} skipped  windows {} ({} dropped or refused)  resets {}{reset}",
                e.hops, e.samples_used, e.samples_skipped, e.windows, e.windows_dropped, e.resets,
            ),
        ]
    }

    fn on_state(&mut self, s: StateSample) {
        if let Some(last) = self.states.back()
            && s.cycle > last.cycle + 1
        {
            self.lost += s.cycle - last.cycle - 1;
        }
        if s.phase == Phase::Stance.code() {
            self.targets.entry(s.stance_id).or_insert(s.apex_target_m);
            while self.targets.len() > 64 {
                self.targets.pop_first();
            }
        }
        if self.states.len() == HISTORY {
            self.states.pop_front();
        }
        self.states.push_back(s);
    }

    fn on_event(&mut self, e: &Event) {
        if e.kind == EventKind::Apex.code() {
            let target = self.targets.get(&e.stance_id).copied();
            self.apexes.push_back((e.stance_id, target, e.value));
            if self.apexes.len() > APEXES_SHOWN {
                self.apexes.pop_front();
            }
        } else if e.kind == EventKind::Fault.code() {
            let reason = FaultReason::from_code(e.reason)
                .map_or(format!("reason {}", e.reason), |r| format!("{r:?}"));
            self.faults.push_back(format!(
                "t {:.3} s cycle {}: {reason} (value {})",
                e.t_s, e.cycle, e.value
            ));
            if self.faults.len() > FAULTS_SHOWN {
                self.faults.pop_front();
            }
        }
    }

    /// The header line: phase, cycle, time, stance, target, flags, stats counters.
    pub fn header(&self) -> String {
        let Some(s) = self.states.back() else {
            return "waiting for hopperd's state samples (hopper/state)…".into();
        };
        let mut flags = Vec::new();
        for (bit, name) in [
            (state_flags::PLAN_ACTIVE, "plan"),
            (state_flags::PLAN_FALLBACK, "FALLBACK"),
            (state_flags::SATURATED, "saturated"),
            (state_flags::DEADLINE_MISSED, "DEADLINE-MISS"),
            (state_flags::OBSERVED, "observed"),
            (state_flags::REPLAN_DUE, "re-solve"),
        ] {
            if s.flags & bit != 0 {
                flags.push(name);
            }
        }
        let misses = self
            .stats
            .as_ref()
            .map_or("?".to_string(), |st| st.deadline_misses.to_string());
        format!(
            "phase {}  cycle {}  t {:.3} s  stance {}  apex target {:.3} m  [{}]  deadline misses {}  lost here {}",
            json::phase_name(s.phase).to_uppercase(),
            s.cycle,
            s.t_s,
            s.stance_id,
            s.apex_target_m,
            flags.join(" "),
            misses,
            self.lost
        )
    }

    /// One value per column (every [`CYCLES_PER_COLUMN`]-th sample), newest last, and its range.
    pub fn column_values(&self, f: fn(&StateSample) -> f64, columns: usize) -> Vec<f64> {
        let step = CYCLES_PER_COLUMN;
        let n = self.states.len();
        let take = (columns * step).min(n);
        self.states
            .iter()
            .skip(n - take)
            .step_by(step)
            .map(f)
            .collect()
    }
}

/// Values scaled to 1..=100 over their own range (Sparkline takes integers), and the range.
fn scaled(values: &[f64]) -> (Vec<u64>, f64, f64) {
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let span = if hi > lo { hi - lo } else { 1.0 };
    let bars = values
        .iter()
        .map(|v| 1 + ((v - lo) / span * 99.0).round() as u64)
        .collect();
    (bars, lo, hi)
}

/// Latency histogram groups (µs upper edges).
const GROUPS_US: [usize; 8] = [5, 10, 20, 50, 100, 200, 500, 1000];

fn latency_groups(s: &Stats) -> Vec<(String, u64)> {
    let mut out = Vec::new();
    let mut lo = 0;
    for &hi in &GROUPS_US {
        let n = s.latency_bins[lo..hi].iter().sum();
        out.push((format!("<{hi}"), n));
        lo = hi;
    }
    out.push((">1ms".into(), s.latency_overflow));
    out
}

/// A sparkline: name, unit, the field, colour, where.
type SparkSpec<'a> = (&'a str, &'a str, fn(&StateSample) -> f64, Color, Rect);

/// `area` cut into `parts` along `direction`.
fn split(direction: Direction, parts: &[Constraint], area: Rect) -> std::rc::Rc<[Rect]> {
    Layout::default()
        .direction(direction)
        .constraints(parts)
        .split(area)
}

pub fn draw(f: &mut Frame, m: &Model) {
    let rows = split(
        Direction::Vertical,
        &[
            Constraint::Length(5),
            Constraint::Length(5),
            Constraint::Length(5),
            Constraint::Length(5),
            Constraint::Min(8),
        ],
        f.area(),
    );
    f.render_widget(
        Paragraph::new({
            let [estimate, counts] = m.model_lines();
            vec![
                Line::from(m.header()),
                Line::from(estimate),
                Line::from(counts),
            ]
        })
        .block(
            Block::default()
                .borders(Borders::ALL)
                .title("hopper tap — q quits"),
        ),
        rows[0],
    );
    let width = rows[1].width.saturating_sub(2) as usize;
    let lines: [SparkSpec; 3] = [
        ("L", "m", |s| s.l_m, Color::Cyan, rows[1]),
        ("La", "m", |s| s.la_m, Color::Yellow, rows[2]),
        ("u", "A", |s| s.u_a, Color::Magenta, rows[3]),
    ];
    for (name, unit, get, color, area) in lines {
        let values = m.column_values(get, width);
        let (bars, lo, hi) = scaled(&values);
        let title = match values.last() {
            Some(last) => format!("{name} = {last:.4} {unit}   (range {lo:.4} … {hi:.4} {unit})"),
            None => format!("{name} ({unit}): no sample yet"),
        };
        f.render_widget(
            Sparkline::default()
                .block(Block::default().borders(Borders::ALL).title(title))
                .data(bars)
                .max(100)
                .style(Style::default().fg(color)),
            area,
        );
    }
    let bottom = split(
        Direction::Horizontal,
        &[
            Constraint::Percentage(34),
            Constraint::Percentage(33),
            Constraint::Percentage(33),
        ],
        rows[4],
    );
    draw_apexes(f, m, bottom[0]);
    draw_latency(f, m, bottom[1]);
    let faults: Vec<Line> = if m.faults.is_empty() {
        vec![Line::from("none")]
    } else {
        m.faults.iter().map(|s| Line::from(s.as_str())).collect()
    };
    f.render_widget(
        Paragraph::new(faults).block(Block::default().borders(Borders::ALL).title("faults")),
        bottom[2],
    );
}

fn draw_apexes(f: &mut Frame, m: &Model, area: Rect) {
    let mut lines = vec![Line::from("stance  target m  apex m  error mm")];
    for &(id, target, apex) in m.apexes.iter().rev() {
        let (t, e) = match target {
            Some(t) => (format!("{t:.4}"), format!("{:+.1}", (apex - t) * 1e3)),
            None => ("?".into(), "?".into()),
        };
        lines.push(Line::from(format!("{id:>6}  {t:>8}  {apex:.4}  {e:>8}")));
    }
    f.render_widget(
        Paragraph::new(lines).block(Block::default().borders(Borders::ALL).title("last apexes")),
        area,
    );
}

fn draw_latency(f: &mut Frame, m: &Model, area: Rect) {
    let Some(s) = m.stats.as_ref() else {
        f.render_widget(
            Paragraph::new("no stats yet (hopper/stats, once a second)").block(
                Block::default()
                    .borders(Borders::ALL)
                    .title("wake-up latency"),
            ),
            area,
        );
        return;
    };
    let p = |q| json::latency_percentile_us(s, q).map_or("?".into(), |v| format!("{v:.0}"));
    let title = format!(
        "wake-up latency µs: p50 {} p99 {} max {:.0}",
        p(0.5),
        p(0.99),
        s.latency_max_s * 1e6
    );
    let groups = latency_groups(s);
    let data: Vec<(&str, u64)> = groups.iter().map(|(l, n)| (l.as_str(), *n)).collect();
    f.render_widget(
        BarChart::default()
            .block(Block::default().borders(Borders::ALL).title(title))
            .data(data.as_slice())
            .bar_width(5)
            .bar_style(Style::default().fg(Color::Green)),
        area,
    );
}

/// Restores the terminal however the view ends.
struct TerminalGuard;

impl Drop for TerminalGuard {
    fn drop(&mut self) {
        ratatui::restore();
    }
}

fn quit_key() -> Result<bool, CliError> {
    let io = |e: std::io::Error| CliError::Runtime(format!("terminal: {e}"));
    while event::poll(Duration::ZERO).map_err(io)? {
        if let event::Event::Key(k) = event::read().map_err(io)?
            && k.kind == KeyEventKind::Press
        {
            let ctrl_c =
                k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL);
            if ctrl_c || matches!(k.code, KeyCode::Char('q') | KeyCode::Esc) {
                return Ok(true);
            }
        }
    }
    Ok(false)
}

pub fn run(ports: &Ports, limit: Option<Duration>) -> Result<(), CliError> {
    let mut terminal = ratatui::try_init()
        .map_err(|e| CliError::Runtime(format!("cannot set up the terminal: {e}")))?;
    let _guard = TerminalGuard;
    let start = Instant::now();
    let mut model = Model::default();
    let mut batch = Vec::new();
    loop {
        if ipc::stop_requested() || limit.is_some_and(|l| start.elapsed() >= l) || quit_key()? {
            return Ok(());
        }
        drain(ports, &mut batch, &mut model.refused)?;
        for r in batch.drain(..) {
            model.take(r);
        }
        terminal
            .draw(|f| draw(f, &model))
            .map_err(|e| CliError::Runtime(format!("terminal: {e}")))?;
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    fn sample(cycle: u64, phase: Phase, stance_id: u64, l_m: f64) -> StateSample {
        StateSample {
            cycle,
            t_s: cycle as f64 * 1e-3,
            phase: phase.code(),
            stance_id,
            l_m,
            apex_target_m: 0.7,
            ..StateSample::zeroed()
        }
    }

    #[test]
    fn the_header_says_whether_the_state_is_the_observers() {
        let mut m = Model::default();
        let mut s = sample(1, Phase::Flight, 1, 0.5);
        m.take(Received::State(s));
        assert!(!m.header().contains("observed"), "{}", m.header());
        s.cycle = 2;
        s.flags = state_flags::OBSERVED;
        m.take(Received::State(s));
        assert!(m.header().contains("observed"), "{}", m.header());
        assert!(!m.header().contains("re-solve"), "{}", m.header());
        // A sample the receding FF re-solves from says so.
        s.cycle = 3;
        s.flags |= state_flags::REPLAN_DUE;
        m.take(Received::State(s));
        assert!(m.header().contains("re-solve"), "{}", m.header());
    }

    #[test]
    fn the_view_shows_phase_apexes_against_targets_latency_and_faults() {
        let mut m = Model::default();
        for c in 0..500 {
            m.take(Received::State(sample(c, Phase::Flight, 2, 0.5)));
        }
        // Cycles 500..=509 missing, then a stance planned to 0.7 m.
        m.take(Received::State(sample(510, Phase::Stance, 3, 0.48)));
        let mut apex = Event::new(EventKind::Apex, 600, 0.6, 3, 0.7021);
        m.take(Received::Event(apex));
        apex.stance_id = 99;
        m.take(Received::Event(apex));
        let mut fault = Event::new(EventKind::Fault, 700, 0.7, 3, 0.2);
        fault.reason = FaultReason::LaOutOfLimits.code();
        m.take(Received::Event(fault));
        let mut st = Stats::zeroed();
        st.latency_bins[12] = 100;
        st.deadline_misses = 3;
        m.take(Received::Stats(Box::new(st)));
        assert!(m.model_lines()[0].contains("no estimate yet"));
        m.take(Received::Model(ModelEstimate {
            gamma_n_per_a: 45.99,
            gamma_std_n_per_a: 0.021,
            f1_n: 1.39,
            f1_std_n: 0.12,
            k_n_per_m: 2270.4,
            k_std_n_per_m: 3.2,
            hops: 12,
            identifying: 1,
            resets: 1,
            reset_reason: ModelResetReason::Covariance.code(),
            ..ModelEstimate::zeroed()
        }));
        assert_eq!(m.lost, 10);
        assert_eq!(m.apexes[0], (3, Some(0.7), 0.7021));
        assert_eq!(m.apexes[1].1, None, "stance 99 was not seen");

        let mut term = Terminal::new(TestBackend::new(160, 40)).unwrap();
        term.draw(|f| draw(f, &m)).unwrap();
        let text: String = term
            .backend()
            .buffer()
            .content()
            .iter()
            .map(|c| c.symbol())
            .collect();
        for want in [
            "phase STANCE",
            "cycle 510",
            "deadline misses 3",
            "lost here 10",
            "L = 0.4800 m",
            "+2.1",
            "LaOutOfLimits",
            "p50 13",
            "model identifying (from the config): γ 45.990 ± 0.021 N/A",
            "f1 1.390 ± 0.120 N",
            "k 2270.4 ± 3.2 N/m",
            "hops 12",
            "last: covariance",
        ] {
            assert!(text.contains(want), "{want:?} not on screen");
        }
    }

    #[test]
    fn columns_take_every_tenth_sample_newest_last() {
        let mut m = Model::default();
        for c in 0..100 {
            m.take(Received::State(sample(c, Phase::Flight, 0, c as f64)));
        }
        assert_eq!(m.column_values(|s| s.l_m, 3), [70.0, 80.0, 90.0]);
        assert_eq!(m.column_values(|s| s.l_m, 50).len(), 10);
        let (bars, lo, hi) = scaled(&[1.0, 2.0, 3.0]);
        assert_eq!((bars, lo, hi), (vec![1, 51, 100], 1.0, 3.0));
    }
}
