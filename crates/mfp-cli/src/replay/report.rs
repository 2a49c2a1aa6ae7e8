//! The report of a replay: the summary lines and the scoring tables on stdout, and the
//! `--metrics-json` document. Reads the summary's JSON, the form every caller sees.

use serde_json::Value;

use super::stop::Outcome;
use crate::agent_type::AgentType;
use crate::error::{CliError, CliResult};
use crate::ros2;

/// `println!` that ignores a closed stdout (`mfp-cli replay … | head` must not panic).
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

/// Everything `mfp-cli replay` prints, then `--metrics-json` when asked for.
pub fn report(summary: &Value, outcome: Outcome, metrics_json: Option<&str>) -> CliResult<()> {
    if let Some(signal) = outcome.signal_name() {
        say!(
            "replay: interrupted ({signal}) after {} messages, at log time {} ns; \
             the output holds everything up to there",
            summary["messages"],
            summary["interrupted"]["last_log_time_ns"]
        );
    }
    print_summary(summary);
    print_tables(summary);
    if let Some(p) = metrics_json {
        write_json(summary, p)?;
    }
    Ok(())
}

/// The summary as `--metrics-json` writes it (pretty, a newline at the end).
pub fn write_json(summary: &Value, path: &str) -> CliResult<()> {
    let text = serde_json::to_string_pretty(summary).unwrap_or_default();
    std::fs::write(path, text + "\n").map_err(|e| CliError(format!("{path}: cannot write: {e}")))
}

fn f3(v: &Value) -> String {
    v.as_f64()
        .map(|x| format!("{x:>9.3}"))
        .unwrap_or_else(|| format!("{:>9}", "-"))
}

/// The scoring table of one class (`title`, e.g. "vehicle (model NAME)") or of the pool.
pub fn print_table(title: &str, m: &Value) {
    if m["scored"].as_u64().unwrap_or(0) == 0 {
        say!("scoring: {title}: no prediction had a fully observed future");
        return;
    }
    let k = m["modes"].as_u64().unwrap_or(0);
    say!(
        "scoring: {title}: {} predictions of {} agents with a fully observed future",
        m["scored"],
        m["agents_scored"],
    );
    if let Some(n) = m["not_observed"].as_u64().filter(|&n| n > 0) {
        say!("  ({n} more not scored: the agent was not observed through their whole future)");
    }
    say!("  {:<22}{:>9}{:>9}", "metric", "MFP", "CV");
    let rows = [
        ("ADE (m)", &m["mfp"]["ade"], &m["cv"]["ade"]),
        ("FDE (m)", &m["mfp"]["fde"], &m["cv"]["fde"]),
    ];
    for (name, a, b) in rows {
        say!("  {:<22}{}{}", name, f3(a), f3(b));
    }
    say!(
        "  {:<22}{}{}",
        format!("minADE_{k} (m)"),
        f3(&m["mfp"]["min_ade"]),
        f3(&Value::Null)
    );
    say!(
        "  {:<22}{}{}",
        format!("minFDE_{k} (m)"),
        f3(&m["mfp"]["min_fde"]),
        f3(&Value::Null)
    );
    say!(
        "  {:<22}{}{}",
        "NLL trajectory (nats)",
        f3(&m["mfp"]["nll"]),
        f3(&m["cv"]["nll"])
    );
    if let Some(at) = m["nll_at"].as_array() {
        for h in at {
            say!(
                "  {:<22}{}{}",
                format!("NLL @{}s (nats)", h["horizon_s"]),
                f3(&h["mfp_nll"]),
                f3(&h["cv_nll"])
            );
        }
    }
    if let Some(at) = m["calibration"]["at"].as_array() {
        for h in at {
            for (q, key) in [(50, "in_50"), (90, "in_90")] {
                say!(
                    "  {:<22}{}{}   (ideal {:.2})",
                    format!("in {q}% region @{}s", h["horizon_s"]),
                    f3(&h[format!("mfp_{key}")]),
                    f3(&h[format!("cv_{key}")]),
                    q as f64 / 100.0
                );
            }
        }
    }
}

/// One table per class, then the pool when there are several classes and it exists.
fn print_tables(s: &Value) {
    let by_type = s["metrics_by_type"].as_object();
    let n = by_type.map_or(0, |m| m.len());
    if let Some(m) = by_type {
        for class in AgentType::ALL {
            if let Some(v) = m.get(class.name()) {
                let name = v["model"]["name"].as_str().unwrap_or("");
                print_table(&format!("{class} (model {name})"), v);
            }
        }
    }
    if n == 0 {
        print_table("all agents", &s["metrics"]);
    } else if n > 1 {
        if s["metrics"]["pooled"] == false {
            say!("scoring: all agents: not pooled (the models' horizons differ)");
        } else {
            print_table("all agents", &s["metrics"]);
        }
    }
    if s["metrics"]["scored"].as_u64().unwrap_or(0) > 0 {
        say!("  (MFP ADE/FDE: most likely mode; CV NLL: Gaussian with per-horizon variance fitted on this log;");
        say!("   in q% region: fraction of true positions inside the highest-density region holding q)");
    }
}

fn print_summary(s: &Value) {
    let short = |h: &Value| {
        let h = h.as_str().unwrap_or("");
        h[..12.min(h.len())].to_string()
    };
    let models: Vec<String> = s["models"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|m| {
            let types: Vec<&str> = m["types"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(Value::as_str)
                .collect();
            let name = m["name"].as_str().unwrap_or("");
            if s["models"].as_array().is_some_and(|a| a.len() == 1) {
                format!("model {name} {}", short(&m["hash"]))
            } else {
                format!(
                    "{}: model {name} {} (dt {} s, {}→{})",
                    types.join("+"),
                    short(&m["hash"]),
                    m["dt"],
                    m["hist_steps"],
                    m["fut_steps"]
                )
            }
        })
        .collect();
    say!(
        "replay: {} → {} ({} input, {})",
        s["input"].as_str().unwrap_or(""),
        s["output"].as_str().unwrap_or(""),
        s["layout"].as_str().unwrap_or(""),
        models.join("; "),
    );
    say!(
        "  {} messages ({} agent states); {} agents, {} predicted, {} never predicted (short history)",
        s["messages"], s["agent_messages"], s["agents"], s["agents_predicted"], s["agents_never_predicted"]
    );
    let by_type: Vec<String> = AgentType::ALL
        .iter()
        .map(|c| format!("{c} {}", s["agents_by_type"][c.name()]))
        .collect();
    let labels: Vec<String> = s["agent_type_labels"]
        .as_object()
        .into_iter()
        .flatten()
        .map(|(k, v)| format!("{k} {v}"))
        .collect();
    say!(
        "  agents by type: {} (labels: {})",
        by_type.join(", "),
        labels.join(", ")
    );
    say!(
        "  {} ticks, {} predicted; {} agent predictions ({:.1} agents/tick); {} agent-ticks skipped for short history, {} stale",
        s["ticks"],
        s["predicted_ticks"],
        s["predictions"],
        s["agents_per_tick"].as_f64().unwrap_or(0.0),
        s["agent_ticks_short_history"],
        s["agent_ticks_stale"]
    );
    say!(
        "  {:.2} s total, {:.2} s predicting ({:.0} ticks/s)",
        s["seconds"].as_f64().unwrap_or(0.0),
        s["predict_seconds"].as_f64().unwrap_or(0.0),
        s["ticks_per_second"].as_f64().unwrap_or(0.0)
    );
    if let Some(m) = s["skipped"].as_object() {
        if m.is_empty() {
            say!("  skipped: nothing");
        } else {
            let parts: Vec<String> = m.iter().map(|(k, v)| format!("{k}: {v}")).collect();
            say!("  skipped: {}", parts.join("; "));
        }
    }
    for line in ros2::summary_lines(&s["ros2"]) {
        say!("  {line}");
    }
    if let Some(e) = s["read_error"].as_str() {
        say!("  warning: reading stopped early: {e}; replayed what came before it");
    }
    if let Some(line) = crate::replay_output::size_line(&s["output_size"]) {
        say!("  {line}");
    }
    if let Some(n) = s["future_past_end_of_log"].as_u64().filter(|&n| n > 0) {
        say!("  {n} predictions not scored: their future runs past the end of the log");
    }
}
