//! The dashboard screen (ratatui): a pure function of a [`MonitorState`] snapshot and the time.
//!
//! Layout, top to bottom: header (source, connection, heartbeat age, vehicle identity, mode,
//! armed); link | attitude | air data and position; the load-factor gauge; wing | overload
//! events; STATUSTEXT; key help. Values older than the stale age are drawn dim with their age.

use ratatui::Frame;
use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph, Widget};

use crate::model::{Connection, LoadOrigin, LoadValue, MonitorState};
use crate::names;

/// What the screen shows besides the state.
#[derive(Debug, Clone, Default)]
pub struct ScreenInfo {
    /// Where the log goes while the screen is up.
    pub log_path: Option<String>,
    /// Description of the local limits (`paper` or the `--limits` file).
    pub limits_label: String,
    /// Refresh rate [Hz].
    pub refresh_hz: f64,
}

/// Colour of a `LoadFactor.status`.
pub fn status_color(status: u8) -> Color {
    match status {
        0 => Color::Green,
        1 => Color::Yellow,
        2 => Color::Red,
        _ => Color::Magenta,
    }
}

fn label(s: &str) -> Span<'static> {
    Span::styled(s.to_string(), Style::new().fg(Color::Gray))
}

fn val(s: String) -> Span<'static> {
    Span::styled(s, Style::new().add_modifier(Modifier::BOLD))
}

fn dim(s: String) -> Span<'static> {
    Span::styled(s, Style::new().fg(Color::DarkGray))
}

fn fmt_opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    match v {
        Some(x) if x.is_finite() => f(x),
        _ => "--".into(),
    }
}

fn block(title: String, stale: Option<f64>) -> Block<'static> {
    let mut b = Block::bordered().title(Span::styled(
        format!(" {title} "),
        Style::new().add_modifier(Modifier::BOLD),
    ));
    if let Some(age) = stale {
        b = b.title(Span::styled(
            format!(" STALE {age:.1} s "),
            Style::new().fg(Color::Red).add_modifier(Modifier::BOLD),
        ));
    }
    b
}

/// Draws the whole screen.
pub fn draw(frame: &mut Frame, s: &MonitorState, now_ns: i64, info: &ScreenInfo) {
    let area = frame.area();
    let [header, middle, gauge, bottom, texts, help] = Layout::vertical([
        Constraint::Length(4),
        Constraint::Length(10),
        Constraint::Length(7),
        Constraint::Length(9),
        Constraint::Min(3),
        Constraint::Length(1),
    ])
    .areas(area);
    draw_header(frame, header, s, now_ns);
    let [link, att, air] = Layout::horizontal([
        Constraint::Percentage(42),
        Constraint::Percentage(22),
        Constraint::Percentage(36),
    ])
    .areas(middle);
    draw_link(frame, link, s, now_ns);
    draw_attitude(frame, att, s, now_ns);
    draw_air(frame, air, s, now_ns);
    draw_gauge(frame, gauge, s, now_ns, info);
    let [wing, events] =
        Layout::horizontal([Constraint::Percentage(40), Constraint::Percentage(60)]).areas(bottom);
    draw_wing(frame, wing, s, now_ns);
    draw_events(frame, events, s, now_ns);
    draw_texts(frame, texts, s, now_ns);
    let mut h = vec![
        Span::styled(" q", Style::new().add_modifier(Modifier::BOLD)),
        label(" quit  "),
        Span::styled("r", Style::new().add_modifier(Modifier::BOLD)),
        label(" reset peaks  "),
        dim(format!("refresh {:.0} Hz", info.refresh_hz)),
    ];
    if let Some(p) = &info.log_path {
        h.push(dim(format!("  log {p}")));
    }
    frame.render_widget(Paragraph::new(Line::from(h)), help);
}

fn draw_header(frame: &mut Frame, area: Rect, s: &MonitorState, now_ns: i64) {
    let conn = s.connection(now_ns);
    let conn_style = match conn {
        Connection::Connected => Style::new().fg(Color::Black).bg(Color::Green),
        Connection::NoData => Style::new().fg(Color::Black).bg(Color::Yellow),
        _ => Style::new().fg(Color::White).bg(Color::Red),
    }
    .add_modifier(Modifier::BOLD);
    let hb = s.heartbeat_age(now_ns);
    let mut l1 = vec![
        Span::styled(format!(" {} ", conn.name()), conn_style),
        label("  heartbeat "),
        val(fmt_opt(hb, |a| format!("{a:.1} s"))),
    ];
    let mut l2 = Vec::new();
    match &s.vehicle {
        Some(v) => {
            let v = &v.value;
            l1.push(label("  mode "));
            l1.push(Span::styled(
                v.mode.clone(),
                Style::new().fg(Color::Cyan).add_modifier(Modifier::BOLD),
            ));
            l1.push(label("  "));
            l1.push(if v.armed {
                Span::styled(
                    "ARMED",
                    Style::new().fg(Color::Red).add_modifier(Modifier::BOLD),
                )
            } else {
                Span::styled("DISARMED", Style::new().fg(Color::Green))
            });
            if v.guided {
                l1.push(label("  GUIDED"));
            }
            l2.push(label(" vehicle "));
            l2.push(val(format!("{}/{}", v.sysid, v.compid)));
            l2.push(label("  type "));
            l2.push(val(names::vehicle_type(v.vehicle_type)));
            l2.push(label("  autopilot "));
            l2.push(val(names::autopilot(v.autopilot)));
            l2.push(label("  status "));
            l2.push(val(names::system_status(v.system_status)));
        }
        None => l2.push(dim(" no vehicle state yet".into())),
    }
    let title = format!(
        "morphwing monitor: {}  {} UTC",
        s.source.label(),
        names::utc_hms(now_ns)
    );
    frame.render_widget(
        Paragraph::new(vec![Line::from(l1), Line::from(l2)]).block(block(title, None)),
        area,
    );
}

fn stale_age(s: &MonitorState, rx_ns: Option<i64>, now_ns: i64) -> Option<f64> {
    rx_ns
        .filter(|&t| s.is_stale(t, now_ns))
        .map(|t| (now_ns - t) as f64 * 1e-9)
}

fn draw_link(frame: &mut Frame, area: Rect, s: &MonitorState, now_ns: i64) {
    let Some(l) = &s.link else {
        frame.render_widget(
            Paragraph::new(dim(" no link status yet".into())).block(block("Link".into(), None)),
            area,
        );
        return;
    };
    let stale = stale_age(s, Some(l.rx_ns), now_ns);
    let l = &l.value;
    let mut lines = vec![
        Line::from(vec![
            label(" frames "),
            val(l.frames_received.to_string()),
            label("  lost "),
            val(format!(
                "{} ({:.2} %)",
                l.frames_lost,
                100.0 * l.loss_fraction
            )),
            label("  rx "),
            val(format!(
                "{:.1}/s {:.1} kB/s",
                l.receive_rate,
                l.byte_rate / 1000.0
            )),
        ]),
        Line::from(vec![
            label(" CRC "),
            val(l.crc_errors.to_string()),
            label("  parse "),
            val(l.parse_errors.to_string()),
            label("  sig "),
            val(l.signature_errors.to_string()),
            label("  unknown id "),
            val(l.unknown_msgids.to_string()),
            label("  reconn "),
            val(l.reconnects.to_string()),
        ]),
        Line::from(label(
            " sys/comp    frames  loss %   rate/s  CRC  sig  seen",
        )),
    ];
    let mut peers: Vec<_> = l.peers.iter().collect();
    peers.sort_by(|a, b| b.receive_rate.total_cmp(&a.receive_rate));
    for p in peers.iter().take(2) {
        let loss_style = if p.loss_fraction > 0.05 {
            Style::new().fg(Color::Red)
        } else if p.loss_fraction > 0.01 {
            Style::new().fg(Color::Yellow)
        } else {
            Style::new()
        };
        lines.push(Line::from(vec![
            Span::raw(format!(
                " {:>3}/{:<3} {:>10} ",
                p.sysid, p.compid, p.frames_received
            )),
            Span::styled(format!("{:>7.2}", 100.0 * p.loss_fraction), loss_style),
            Span::raw(format!(
                " {:>8.1} {:>4} {:>4} {:>4.1}s",
                p.receive_rate, p.crc_errors, p.signature_errors, p.last_seen_age
            )),
        ]));
    }
    if peers.len() > 2 {
        lines.push(Line::from(dim(format!(
            " (+{} more peers)",
            peers.len() - 2
        ))));
    }
    // Top message rates of the vehicle (the target in the state, else the busiest peer).
    let target = s.vehicle.as_ref().map(|v| (v.value.sysid, v.value.compid));
    let peer = target
        .and_then(|t| l.peers.iter().find(|p| (p.sysid, p.compid) == t))
        .or(peers.first().copied());
    if let Some(p) = peer {
        let mut rates: Vec<(u32, f64)> = p
            .msg_ids
            .iter()
            .copied()
            .zip(p.msg_rates.iter().copied())
            .collect();
        rates.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        // Laid out by hand, entry by entry, so that a name and its rate stay on one line.
        let width = area.width.saturating_sub(2) as usize;
        let mut spans = vec![label(" rates ")];
        let mut used = 7;
        for (id, r) in rates.iter().take(12) {
            let entry = format!("{} {:.1}  ", names::message(*id), r);
            let n = entry.chars().count();
            if used + n > width && used > 7 {
                lines.push(Line::from(std::mem::take(&mut spans)));
                spans.push(Span::raw("       "));
                used = 7;
            }
            used += n;
            spans.push(Span::raw(entry));
        }
        lines.push(Line::from(spans));
    }
    frame.render_widget(
        Paragraph::new(lines).block(block(format!("Link {}", l.url), stale)),
        area,
    );
}

fn draw_attitude(frame: &mut Frame, area: Rect, s: &MonitorState, now_ns: i64) {
    let Some(a) = &s.attitude else {
        frame.render_widget(
            Paragraph::new(dim(" no attitude yet".into())).block(block("Attitude".into(), None)),
            area,
        );
        return;
    };
    let stale = stale_age(s, Some(a.rx_ns), now_ns);
    let v = a.value;
    let mut lines = vec![
        Line::from(vec![
            label(" roll    "),
            val(format!("{:+7.1}°", v.roll.to_degrees())),
        ]),
        Line::from(vec![
            label(" pitch   "),
            val(format!("{:+7.1}°", v.pitch.to_degrees())),
        ]),
        Line::from(vec![
            label(" heading "),
            val(format!("{:7.1}°", v.heading.to_degrees())),
        ]),
        Line::from(dim(" right wing down +".into())),
        Line::from(dim(" nose up +".into())),
    ];
    if let Some(w) = s.body_rates_flu {
        // FLU body rates -> aircraft (FRD) p, q, r.
        lines.push(Line::from(vec![
            label(" p q r "),
            Span::raw(format!(
                "{:+.0} {:+.0} {:+.0} °/s",
                w[0].to_degrees(),
                (-w[1]).to_degrees(),
                (-w[2]).to_degrees()
            )),
        ]));
    }
    frame.render_widget(
        Paragraph::new(lines).block(block("Attitude".into(), stale)),
        area,
    );
}

fn draw_air(frame: &mut Frame, area: Rect, s: &MonitorState, now_ns: i64) {
    let ad = s.airdata.as_ref();
    let stale = stale_age(s, ad.map(|a| a.rx_ns), now_ns);
    let a = ad.map(|a| &a.value);
    let mut lines = vec![
        Line::from(vec![
            label(" airspeed    "),
            val(fmt_opt(a.map(|a| a.airspeed), |v| format!("{v:7.1} m/s"))),
        ]),
        Line::from(vec![
            label(" groundspeed "),
            val(fmt_opt(a.map(|a| a.groundspeed), |v| {
                format!("{v:7.1} m/s")
            })),
        ]),
        Line::from(vec![
            label(" altitude    "),
            val(fmt_opt(a.map(|a| a.altitude), |v| {
                format!("{v:7.1} m AMSL")
            })),
        ]),
        Line::from(vec![
            label(" rel. alt    "),
            val(fmt_opt(s.rel_alt.as_ref().map(|h| h.value), |v| {
                format!("{v:7.1} m")
            })),
        ]),
        Line::from(vec![
            label(" climb       "),
            val(fmt_opt(a.map(|a| a.climb_rate), |v| {
                format!("{v:+7.1} m/s")
            })),
            label("  thr "),
            val(fmt_opt(a.map(|a| a.throttle), |v| {
                format!("{:.0} %", 100.0 * v)
            })),
        ]),
    ];
    if let Some(g) = &s.global {
        let g = &g.value;
        let fix = if g.status.status >= 0 {
            "fix"
        } else {
            "no fix"
        };
        lines.push(Line::from(vec![
            label(" GPS "),
            Span::raw(format!("{:.6} {:.6} {fix}", g.latitude, g.longitude)),
        ]));
    }
    if let Some(b) = &s.battery {
        let b = &b.value;
        let mut t = format!("{:.2} V", b.voltage);
        if b.percentage.is_finite() {
            t.push_str(&format!("  {:.0} %", 100.0 * b.percentage));
        }
        if b.current.is_finite() {
            t.push_str(&format!("  {:+.1} A", b.current));
        }
        lines.push(Line::from(vec![label(" battery "), Span::raw(t)]));
    }
    frame.render_widget(
        Paragraph::new(lines).block(block("Air data / position".into(), stale)),
        area,
    );
}

/// The horizontal load-factor gauge: the scale spans the negative to the positive ultimate
/// load factor, with the limit and warning marks, the current value and the peaks.
pub struct LoadGauge<'a> {
    /// The evaluation shown.
    pub value: Option<&'a LoadValue>,
    /// Warning fraction of the limits [1].
    pub warning_fraction: f64,
    /// Peaks [g].
    pub peak_positive: Option<f64>,
    /// Peaks [g].
    pub peak_negative: Option<f64>,
    /// Limits to draw before any value arrived: (limit+, limit-, ultimate+, ultimate-) [g].
    pub default_limits: (f64, f64, f64, f64),
}

impl LoadGauge<'_> {
    fn limits(&self) -> (f64, f64, f64, f64) {
        match self.value {
            Some(v)
                if v.ultimate_positive > v.ultimate_negative
                    && v.ultimate_positive.is_finite()
                    && v.ultimate_negative.is_finite() =>
            {
                (
                    v.limit_positive,
                    v.limit_negative,
                    v.ultimate_positive,
                    v.ultimate_negative,
                )
            }
            _ => self.default_limits,
        }
    }
}

impl Widget for LoadGauge<'_> {
    fn render(self, area: Rect, buf: &mut Buffer) {
        if area.width < 10 || area.height < 4 {
            return;
        }
        let (lp, ln, up, un) = self.limits();
        let (wp, wn) = (lp * self.warning_fraction, ln * self.warning_fraction);
        let w = area.width as f64;
        let col = |v: f64| -> u16 {
            let f = ((v.clamp(un, up) - un) / (up - un) * (w - 1.0)).round();
            area.x + (f.max(0.0) as u16).min(area.width - 1)
        };
        let val_at = |c: u16| un + (c - area.x) as f64 / (w - 1.0) * (up - un);
        let (y_lab, y_tick, y_bar, y_mark) = (area.y, area.y + 1, area.y + 2, area.y + 3);
        // Zone of each column: red beyond a limit, yellow beyond a warning level, green within.
        let zone = |v: f64| {
            if v > lp || v < ln {
                Color::Red
            } else if v > wp || v < wn {
                Color::Yellow
            } else {
                Color::Green
            }
        };
        let current = self.value.map(|v| v.n_z).filter(|v| v.is_finite());
        let status = self.value.map(|v| v.status).unwrap_or(0);
        let x0 = col(0.0);
        let xc = current.map(col);
        for c in area.x..area.x + area.width {
            let v = val_at(c);
            let filled = match xc {
                Some(xc) => (xc >= x0 && c >= x0 && c <= xc) || (xc < x0 && c <= x0 && c >= xc),
                None => false,
            };
            if let Some(cell) = buf.cell_mut((c, y_bar)) {
                if filled {
                    cell.set_char('█')
                        .set_style(Style::new().fg(status_color(status)));
                } else {
                    cell.set_char('─').set_style(Style::new().fg(zone(v)));
                }
            }
        }
        // Marks: ultimates, limits, warnings, 0 g and 1 g; labels in priority order, dropped
        // where they would overlap one already placed.
        let marks: [(f64, char, Color); 8] = [
            (un, '┃', Color::Magenta),
            (up, '┃', Color::Magenta),
            (ln, '┃', Color::Red),
            (lp, '┃', Color::Red),
            (0.0, '┆', Color::Gray),
            (1.0, '┆', Color::Gray),
            (wn, '│', Color::Yellow),
            (wp, '│', Color::Yellow),
        ];
        let mut used = vec![false; area.width as usize + 2];
        for (v, ch, color) in marks {
            let x = col(v);
            if let Some(cell) = buf.cell_mut((x, y_tick)) {
                cell.set_char(ch).set_style(Style::new().fg(color));
            }
            let text = if v == 0.0 {
                "0".to_string()
            } else if (v - v.round()).abs() < 1e-9 {
                format!("{v:+.0}")
            } else if (v * 10.0 - (v * 10.0).round()).abs() < 1e-9 {
                format!("{v:+.1}")
            } else {
                format!("{v:+.2}")
            };
            let len = text.chars().count() as u16;
            let start = x
                .saturating_sub(len / 2)
                .max(area.x)
                .min(area.x + area.width - len.min(area.width));
            let (a, b) = ((start - area.x) as usize, (start - area.x + len) as usize);
            // One free cell on each side keeps neighbouring labels apart.
            let lo = a.saturating_sub(1);
            let hi = (b + 1).min(used.len());
            if used[lo..hi].iter().any(|&u| u) {
                continue;
            }
            used[a..b].iter_mut().for_each(|u| *u = true);
            buf.set_string(start, y_lab, &text, Style::new().fg(color));
        }
        // Markers row: peaks (△) and the current value (▲, or ◀ ▶ when off the scale).
        for p in [self.peak_negative, self.peak_positive]
            .into_iter()
            .flatten()
        {
            if let Some(cell) = buf.cell_mut((col(p), y_mark)) {
                cell.set_char('△').set_style(Style::new().fg(Color::White));
            }
        }
        if let Some(v) = current {
            let ch = if v > up {
                '▶'
            } else if v < un {
                '◀'
            } else {
                '▲'
            };
            if let Some(cell) = buf.cell_mut((col(v), y_mark)) {
                cell.set_char(ch).set_style(
                    Style::new()
                        .fg(status_color(status))
                        .add_modifier(Modifier::BOLD),
                );
            }
        }
    }
}

fn draw_gauge(frame: &mut Frame, area: Rect, s: &MonitorState, now_ns: i64, info: &ScreenInfo) {
    let current = s.load(now_ns);
    let origin = current.map(|c| c.1).unwrap_or(LoadOrigin::Local);
    let title = match origin {
        LoadOrigin::Node => "Load factor n_z [g]: loads node".to_string(),
        LoadOrigin::Local => format!("Load factor n_z [g]: local, limits {}", info.limits_label),
    };
    let stale = stale_age(s, current.map(|c| c.0.rx_ns), now_ns);
    let b = block(title, stale);
    let inner = b.inner(area);
    frame.render_widget(b, area);
    if inner.height < 5 {
        return;
    }
    let [g, text] = Layout::vertical([Constraint::Length(4), Constraint::Length(1)]).areas(inner);
    let v = current.map(|c| &c.0.value);
    let default_limits = s
        .loads
        .local
        .as_ref()
        .or(s.loads.node.as_ref())
        .map(|x| {
            (
                x.value.limit_positive,
                x.value.limit_negative,
                x.value.ultimate_positive,
                x.value.ultimate_negative,
            )
        })
        .unwrap_or((2.5, -1.0, 3.75, -1.5)); // paper sect. 5 limits x 1.5 (14 CFR 23.303)
    let gauge = LoadGauge {
        value: v,
        warning_fraction: s.loads.warning_fraction,
        peak_positive: s.loads.peak_positive.map(|p| p.n_z),
        peak_negative: s.loads.peak_negative.map(|p| p.n_z),
        default_limits,
    };
    frame.render_widget(gauge, g);
    let mut spans = Vec::new();
    match v {
        Some(v) => {
            spans.push(label(" n_z "));
            spans.push(Span::styled(
                format!("{:+.2} g", v.n_z),
                Style::new()
                    .fg(status_color(v.status))
                    .add_modifier(Modifier::BOLD),
            ));
            spans.push(label(format!(" (raw {:+.2})  ", v.n_z_raw).as_str()));
            spans.push(Span::styled(
                format!(" {} ", names::load_status(v.status)),
                Style::new()
                    .fg(Color::Black)
                    .bg(status_color(v.status))
                    .add_modifier(Modifier::BOLD),
            ));
            spans.push(label("  margin "));
            spans.push(val(fmt_opt(Some(v.margin), |m| format!("{m:+.2}"))));
            spans.push(dim(format!(
                " (load {} skel {} skin {})",
                fmt_opt(Some(v.margin_load), |m| format!("{m:+.2}")),
                fmt_opt(Some(v.margin_skeleton), |m| format!("{m:+.2}")),
                fmt_opt(Some(v.margin_skin), |m| format!("{m:+.2}")),
            )));
        }
        None => spans.push(dim(" no load factor yet".into())),
    }
    spans.push(label("  peak "));
    spans.push(val(format!(
        "{} / {} g",
        fmt_opt(s.loads.peak_positive.map(|p| p.n_z), |p| format!("{p:+.2}")),
        fmt_opt(s.loads.peak_negative.map(|p| p.n_z), |p| format!("{p:+.2}")),
    )));
    frame.render_widget(Paragraph::new(Line::from(spans)), text);
}

fn draw_wing(frame: &mut Frame, area: Rect, s: &MonitorState, now_ns: i64) {
    let mut lines = Vec::new();
    let phase = s.wing_phase();
    let phase_style = match phase.as_deref() {
        Some("DEPLOYED_LOCKED") => Style::new().fg(Color::Green),
        Some("DEPLOYING") | Some("RELEASED") => Style::new().fg(Color::Yellow),
        Some("FAULT") => Style::new().fg(Color::Red),
        _ => Style::new(),
    }
    .add_modifier(Modifier::BOLD);
    lines.push(Line::from(vec![
        label(" phase     "),
        Span::styled(
            phase.unwrap_or_else(|| "no release seen".into()),
            phase_style,
        ),
    ]));
    lines.push(Line::from(vec![
        label(" released  "),
        val(fmt_opt(s.time_since_release(now_ns), |t| {
            format!("{t:.3} s ago")
        })),
    ]));
    let mav_only = !s.source.has_lock_states();
    match &s.wing.deployment {
        Some(d) => lines.push(Line::from(vec![
            label(" semi-span "),
            val(format!("{:.3} m", d.value.semi_span)),
            dim(format!("  x{:.2}  {}", d.value.span_ratio, d.value.model)),
        ])),
        None => lines.push(Line::from(vec![
            label(" semi-span "),
            dim(if mav_only {
                "n/a (MAVLink only)".into()
            } else {
                "--".into()
            }),
        ])),
    }
    match (s.locked_units(), s.unit_locks()) {
        (Some((n, total)), Some(states)) => {
            let all = n == total && total > 0;
            lines.push(Line::from(vec![
                label(" locks     "),
                Span::styled(
                    format!("{n}/{total} locked"),
                    Style::new()
                        .fg(if all { Color::Green } else { Color::Yellow })
                        .add_modifier(Modifier::BOLD),
                ),
            ]));
            let mut spans = vec![Span::raw(" ")];
            for (i, st) in states.iter().enumerate() {
                let (t, c) = match *st {
                    morphwing_msgs::msg::UnitState::LOCKED => ("L", Color::Green),
                    morphwing_msgs::msg::UnitState::LOCK_FAILED => ("F", Color::Red),
                    _ => ("-", Color::Yellow),
                };
                spans.push(Span::styled(
                    format!("{}:{t} ", i + 1),
                    Style::new().fg(c).add_modifier(Modifier::BOLD),
                ));
            }
            lines.push(Line::from(spans));
            lines.push(Line::from(dim(
                " L locked  - unlocked  F lock failed (root 1 first)".into(),
            )));
        }
        _ => lines.push(Line::from(vec![
            label(" locks     "),
            dim(if mav_only {
                "n/a (MAVLink only)".into()
            } else {
                "no lock status yet".into()
            }),
        ])),
    }
    let rx = s
        .wing
        .deployment
        .as_ref()
        .map(|d| d.rx_ns)
        .or(s.wing.lock.as_ref().map(|l| l.rx_ns));
    // The lock status is latched and sent on change only: it is not stale when old.
    let stale = s
        .wing
        .deployment
        .as_ref()
        .and_then(|d| stale_age(s, Some(d.rx_ns), now_ns));
    let _ = rx;
    frame.render_widget(
        Paragraph::new(lines).block(block("Wing".into(), stale)),
        area,
    );
}

fn draw_events(frame: &mut Frame, area: Rect, s: &MonitorState, now_ns: i64) {
    let shown = s.shown_events(now_ns);
    let origin = if shown.first().is_some_and(|e| e.origin == LoadOrigin::Node) {
        "loads node"
    } else {
        "local"
    };
    let mut lines = vec![Line::from(label(
        " kind               peak g   dur s  limit g  start UTC  wing",
    ))];
    let rows = area.height.saturating_sub(3) as usize;
    for e in shown.iter().rev().take(rows) {
        let c = status_color(if e.kind == 4 { 3 } else { e.kind });
        let state = if e.in_progress { "*" } else { " " };
        lines.push(Line::from(vec![
            Span::styled(
                format!(" {:<17}{state}", names::event_kind(e.kind)),
                Style::new().fg(c).add_modifier(Modifier::BOLD),
            ),
            Span::raw(format!(
                "{:+7.2} {:>7.3} {:+8.2}  {}  {}",
                e.peak_n_z,
                e.duration_s,
                e.limit,
                names::utc_hms(e.start_ns),
                if e.wing_locked {
                    "locked"
                } else {
                    "NOT locked/unknown"
                }
            )),
        ]));
    }
    if shown.is_empty() {
        lines.push(Line::from(dim(" none".into())));
    }
    frame.render_widget(
        Paragraph::new(lines).block(block(
            format!("Overload events ({origin}, * = in progress)"),
            None,
        )),
        area,
    );
}

fn draw_texts(frame: &mut Frame, area: Rect, s: &MonitorState, _now_ns: i64) {
    let rows = area.height.saturating_sub(2) as usize;
    let skip = s.texts.len().saturating_sub(rows);
    let lines: Vec<Line> = s
        .texts
        .iter()
        .skip(skip)
        .map(|t| {
            let sev = t.value.severity;
            let c = match sev {
                0..=3 => Color::Red,
                4 => Color::Yellow,
                5 => Color::Cyan,
                _ => Color::Gray,
            };
            Line::from(vec![
                dim(format!(" {} ", names::utc_hms(t.rx_ns))),
                Span::styled(format!("{:<9}", names::severity(sev)), Style::new().fg(c)),
                Span::raw(t.value.text.clone()),
            ])
        })
        .collect();
    frame.render_widget(
        Paragraph::new(lines).block(block("Status text".into(), None)),
        area,
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Model, ModelSettings, Source, Update};
    use morphwing_loads::Limits;
    use morphwing_msgs::msg::{LoadFactor, VehicleState};
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    const T0: i64 = 1_700_000_000_000_000_000;

    fn render(m: &Model, w: u16, h: u16) -> Buffer {
        let mut t = Terminal::new(TestBackend::new(w, h)).expect("test terminal");
        let info = ScreenInfo {
            log_path: None,
            limits_label: "paper".into(),
            refresh_hz: 10.0,
        };
        t.draw(|f| draw(f, m.state(), T0, &info)).expect("draw");
        t.backend().buffer().clone()
    }

    fn text(b: &Buffer) -> String {
        let mut s = String::new();
        for y in 0..b.area.height {
            for x in 0..b.area.width {
                s.push_str(b[(x, y)].symbol());
            }
            s.push('\n');
        }
        s
    }

    fn ros_model() -> Model {
        Model::new(
            Source::Ros {
                domain: 3,
                namespaces: ["/uav".into(), "/wing".into(), "/loads".into()],
            },
            T0,
            ModelSettings::default(),
            Limits::paper(),
        )
    }

    #[test]
    fn gauge_marks_and_current_value_colour() {
        let v = LoadValue {
            n_z: 2.7,
            n_z_raw: 2.7,
            limit_positive: 2.5,
            limit_negative: -1.0,
            ultimate_positive: 3.75,
            ultimate_negative: -1.5,
            status: 2,
            margin: -0.07,
            margin_load: -0.07,
            margin_skeleton: 1.0,
            margin_skin: 0.1,
        };
        let area = Rect::new(0, 0, 106, 4);
        let mut buf = Buffer::empty(area);
        LoadGauge {
            value: Some(&v),
            warning_fraction: 0.9,
            peak_positive: Some(3.0),
            peak_negative: Some(-0.5),
            default_limits: (2.5, -1.0, 3.75, -1.5),
        }
        .render(area, &mut buf);
        // Scale: -1.5 .. +3.75 over 105 cells = 20 cells per g.
        let col = |v: f64| ((v + 1.5) * 20.0).round() as u16;
        assert_eq!(buf[(col(2.5), 1)].symbol(), "┃");
        assert_eq!(buf[(col(-1.0), 1)].symbol(), "┃");
        assert_eq!(buf[(col(2.25), 1)].symbol(), "│");
        assert_eq!(buf[(col(0.0), 1)].symbol(), "┆");
        // The bar is filled from 0 to 2.7 g in the LIMIT_EXCEEDED colour.
        assert_eq!(buf[(col(2.7), 2)].symbol(), "█");
        assert_eq!(buf[(col(2.7), 2)].fg, Color::Red);
        assert_eq!(buf[(col(0.5), 2)].symbol(), "█");
        assert_eq!(buf[(col(-0.5), 2)].symbol(), "─");
        assert_eq!(buf[(col(3.2), 2)].symbol(), "─");
        // Markers: current and peaks.
        assert_eq!(buf[(col(2.7), 3)].symbol(), "▲");
        assert_eq!(buf[(col(3.0), 3)].symbol(), "△");
        assert_eq!(buf[(col(-0.5), 3)].symbol(), "△");
        // Labels of the limits are on the scale row.
        let row0: String = (0..area.width).map(|x| buf[(x, 0)].symbol()).collect();
        assert!(
            row0.contains("+2.5") && row0.contains("-1.5") && row0.contains("+3.75"),
            "{row0}"
        );
    }

    #[test]
    fn screen_shows_the_values() {
        let mut m = ros_model();
        m.apply(
            Update::Vehicle(VehicleState {
                connected: true,
                armed: true,
                mode: "FBWA".into(),
                vehicle_type: 1,
                autopilot: 3,
                system_status: 4,
                sysid: 1,
                compid: 1,
                ..Default::default()
            }),
            T0,
        );
        m.apply(
            Update::LoadFactor(LoadFactor {
                n_z: 2.31,
                n_z_raw: 2.33,
                limit_positive: 2.5,
                limit_negative: -1.0,
                ultimate_positive: 3.75,
                ultimate_negative: -1.5,
                status: 1,
                ..Default::default()
            }),
            T0,
        );
        let t = text(&render(&m, 140, 42));
        assert!(t.contains("FBWA"), "{t}");
        assert!(t.contains("ARMED"));
        assert!(t.contains("FIXED_WING") && t.contains("ARDUPILOTMEGA") && t.contains("ACTIVE"));
        assert!(t.contains("+2.31 g") && t.contains("WARNING"), "{t}");
        assert!(t.contains("loads node"));
        assert!(t.contains("no lock status yet"));
        // A small terminal does not panic.
        let _ = render(&m, 40, 10);
        let _ = render(&m, 1, 1);
    }

    #[test]
    fn mavlink_only_has_no_lock_states() {
        let m = Model::new(
            Source::Mavlink {
                url: "tcpout:127.0.0.1:5760".into(),
                wing_from_ros: false,
            },
            T0,
            ModelSettings::default(),
            Limits::paper(),
        );
        let t = text(&render(&m, 140, 42));
        assert!(t.contains("n/a (MAVLink only)"), "{t}");
        assert!(t.contains("NO DATA"));
    }
}
