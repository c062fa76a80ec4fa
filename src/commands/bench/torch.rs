//! The PyTorch comparison: the same network-and-optimiser fine-tune in PyTorch on the CPU
//! (`bench/finetune_torch.py`), compared in the same clock on both sides.

use super::options::Args;
use super::report::Report;
use serde_json::Value;
use std::path::Path;
use std::process::Command;

/// Runs the PyTorch script, which prints a JSON object of its figures or
/// `{"skipped": reason}`; a missing interpreter or torch skips the comparison.
pub(super) fn bench(args: &Args, report: &mut Report) {
    let script = args.torch_script.clone().unwrap_or_else(|| {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("bench")
            .join("finetune_torch.py")
    });
    // (PyTorch's figure, ours in the same clock, the ratio's key, what): CPU time against the
    // thread's CPU time, wall time against wall time.
    let keys = [
        (
            "torch_finetune5k_dense_s",
            "network_finetune5k_dense_s",
            "torch_ratio_dense",
            "PyTorch (CPU), the same 5000 updates, dense, process CPU time",
        ),
        (
            "torch_finetune5k_dense_wall_s",
            "network_finetune5k_dense_wall_s",
            "torch_ratio_dense_wall",
            "the same, wall time",
        ),
        (
            "torch_finetune5k_one_edge_s",
            "network_finetune5k_one_edge_s",
            "torch_ratio_one_edge",
            "PyTorch (CPU), the same 5000 updates, one edge, process CPU time",
        ),
        (
            "torch_finetune5k_one_edge_wall_s",
            "network_finetune5k_one_edge_wall_s",
            "torch_ratio_one_edge_wall",
            "the same, wall time",
        ),
    ];
    let skip_all = |report: &mut Report, why: String| {
        for (key, ..) in keys {
            report.skip(key, why.clone());
        }
    };
    if !script.is_file() {
        skip_all(report, format!("no script at {}", script.display()));
        return;
    }
    // PyTorch takes many times as long as we do: quick times 500 updates and scales them.
    let (updates, reps) = if args.quick { (500, 1) } else { (5000, 1) };
    let output = Command::new(&args.python)
        .arg(&script)
        .arg("--json")
        .args(["--threads", &args.threads.to_string()])
        .args(["--updates", &updates.to_string()])
        .args(["--reps", &reps.to_string()])
        .output();
    let output = match output {
        Ok(output) if output.status.success() => output,
        Ok(output) => {
            let stderr = String::from_utf8_lossy(&output.stderr);
            let last = stderr.lines().last().unwrap_or("").to_string();
            skip_all(report, format!("the script failed: {last}"));
            return;
        }
        Err(e) => {
            skip_all(report, format!("cannot run {}: {e}", args.python.display()));
            return;
        }
    };
    let parsed: Result<Value, _> = serde_json::from_slice(&output.stdout);
    let value = match parsed {
        Ok(value) => value,
        Err(e) => {
            skip_all(report, format!("the script's output is not JSON: {e}"));
            return;
        }
    };
    if let Some(why) = value.get("skipped").and_then(Value::as_str) {
        skip_all(report, why.to_string());
        return;
    }
    for (key, ours, ratio_key, what) in keys {
        let short_key = key.trim_start_matches("torch_");
        let Some(seconds) = value.get(short_key).and_then(Value::as_f64) else {
            report.skip(key, format!("the script reported no `{short_key}`"));
            continue;
        };
        report.add(key, seconds, None, what);
        if let Some(ours) = report.value(ours) {
            report.add(
                ratio_key,
                seconds / ours,
                None,
                "PyTorch's time / ours in the same clock (above 1: we are faster)",
            );
        }
    }
}
