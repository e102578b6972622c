//! `report.html`: the benchmark as a page that opens from disk, no server.
//!
//! It sits beside `report.md` in the benchmark folder and refers to the
//! folder's own files by relative path: the success plot, and per episode
//! (`episodes/<id>/`) the top-down `map.png` and, when `--save-frames` kept
//! them, the camera frames with a player (a slider and a play button) and,
//! with `--video`, the animated `episode.webp`. Per
//! step it lists the model's raw text, the parsed actions, the stop cause,
//! errors, collisions and the decision's timings (`timings.jsonl`). The
//! page is built from the folder, so a merged folder gets the same page as
//! one run. Once every image has loaded, a script writes the counts into
//! `<body data-episodes data-images data-images-decoded>`, which the
//! headless-browser check in CI reads.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::metrics::{SUCCESS_THRESHOLDS, threshold_key};
use crate::report::Report;

/// Most steps listed per episode (the page stays usable for long runs).
const MAX_STEPS_SHOWN: usize = 500;
/// Largest per-episode file read, bytes.
const MAX_FILE_BYTES: u64 = 64 << 20;

/// Writes `dir/report.html` for the benchmark folder `dir`.
pub fn write_report_html(dir: &Path, report: &Report) -> Result<()> {
    let episodes = read_episodes(dir)?;
    let page = render(report, &episodes);
    crate::files::write_atomic(&dir.join("report.html"), page.as_bytes())
}

/// What the page shows of one episode run.
struct EpisodeView {
    id: String,
    summary: serde_json::Value,
    steps: Vec<serde_json::Value>,
    timings: Vec<serde_json::Value>,
    has_map: bool,
    /// `episode.webp` (`--video`) is there.
    has_video: bool,
    frames: Vec<String>,
}

fn read_text(path: &Path) -> Result<Option<String>> {
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    match std::fs::metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io(e)),
        Ok(m) if m.len() > MAX_FILE_BYTES => {
            return Err(io(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("more than {MAX_FILE_BYTES} bytes (the limit for the page's inputs)"),
            )));
        }
        Ok(_) => {}
    }
    std::fs::read_to_string(path).map(Some).map_err(io)
}

fn json_lines(path: &Path) -> Result<Vec<serde_json::Value>> {
    let Some(text) = read_text(path)? else {
        return Ok(Vec::new());
    };
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            serde_json::from_str(l).map_err(|source| Error::Json {
                path: path.to_path_buf(),
                source,
            })
        })
        .collect()
}

fn read_episodes(dir: &Path) -> Result<Vec<EpisodeView>> {
    let root = dir.join("episodes");
    // The runs `shard.json` names: a folder an earlier run left there is not this one's.
    let listed = match crate::shard::ShardManifest::read(dir) {
        Ok(m) => Some(m.episode_ids()),
        Err(_) if !dir.join("shard.json").exists() => None,
        Err(e) => return Err(e),
    };
    let mut ids: Vec<PathBuf> = match std::fs::read_dir(&root) {
        Ok(entries) => entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_dir())
            .filter(|p| {
                listed.as_ref().is_none_or(|ids| {
                    p.file_name()
                        .is_some_and(|n| ids.contains(&*n.to_string_lossy()))
                })
            })
            .collect(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        Err(source) => return Err(Error::Io { path: root, source }),
    };
    ids.sort();
    let mut out = Vec::with_capacity(ids.len());
    for d in ids {
        let id = d
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let summary = match read_text(&d.join("episode.json"))? {
            Some(t) => serde_json::from_str(&t).map_err(|source| Error::Json {
                path: d.join("episode.json"),
                source,
            })?,
            None => serde_json::Value::Null,
        };
        let mut frames: Vec<String> = std::fs::read_dir(&d)
            .map_err(|source| Error::Io {
                path: d.clone(),
                source,
            })?
            .filter_map(std::result::Result::ok)
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| {
                n.starts_with("frame_")
                    && Path::new(n)
                        .extension()
                        .is_some_and(|x| x.eq_ignore_ascii_case("png"))
            })
            .collect();
        frames.sort();
        out.push(EpisodeView {
            summary,
            steps: json_lines(&d.join("steps.jsonl"))?,
            timings: json_lines(&d.join("timings.jsonl"))?,
            has_map: d.join("map.png").is_file(),
            has_video: d.join("episode.webp").is_file(),
            frames,
            id,
        });
    }
    Ok(out)
}

/// HTML-escapes text for element content and quoted attributes.
fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c if c.is_control() && c != '\n' && c != '\t' => out.push('\u{fffd}'),
            c => out.push(c),
        }
    }
    out
}

/// A path segment of a relative URL (episode ids and frame names).
fn url(s: &str) -> String {
    let mut out = String::new();
    for b in s.bytes() {
        if b.is_ascii_alphanumeric() || b"-_.~".contains(&b) {
            out.push(b as char);
        } else {
            let _ = write!(out, "%{b:02X}");
        }
    }
    out
}

/// A JSON value as short text (strings unquoted, null as a dash).
fn show(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::Null => "–".into(),
        serde_json::Value::String(s) => s.clone(),
        serde_json::Value::Array(a) => a.iter().map(show).collect::<Vec<_>>().join("; "),
        other => other.to_string(),
    }
}

const STYLE: &str = "body{font:14px/1.4 system-ui,sans-serif;margin:24px;color:#222}\
table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ccc;padding:3px 6px;text-align:right}\
th{background:#f2f2f2}td.t{text-align:left;max-width:520px;white-space:pre-wrap;word-break:break-word}\
details{border:1px solid #ddd;border-radius:6px;margin:8px 0;padding:6px 10px}\
summary{cursor:pointer;font-weight:600}.ok{color:#1a7f37}.bad{color:#b42318}\
.row{display:flex;gap:16px;flex-wrap:wrap;align-items:flex-start}\
.strip{display:flex;gap:4px;overflow-x:auto;max-width:100%}.strip img{height:72px}\
.player img{max-width:480px;display:block}";

const SCRIPT: &str = r"
function player(root) {
  const frames = JSON.parse(root.dataset.frames);
  const img = root.querySelector('img.big');
  const range = root.querySelector('input');
  const label = root.querySelector('span');
  const show = (i) => { img.src = root.dataset.dir + frames[i]; range.value = i; label.textContent = (i + 1) + ' / ' + frames.length; };
  range.addEventListener('input', () => show(+range.value));
  let timer = null;
  root.querySelector('button').addEventListener('click', () => {
    if (timer) { clearInterval(timer); timer = null; return; }
    timer = setInterval(() => show((+range.value + 1) % frames.length), 400);
  });
  show(0);
}
document.querySelectorAll('.player').forEach(player);
window.addEventListener('load', () => {
  const imgs = Array.from(document.images);
  document.body.dataset.episodes = document.querySelectorAll('details.episode').length;
  document.body.dataset.images = imgs.length;
  document.body.dataset.imagesDecoded = imgs.filter((i) => i.complete && i.naturalWidth > 0).length;
});
";

fn render(report: &Report, episodes: &[EpisodeView]) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>EgoActor benchmark: {}</title><style>{STYLE}</style></head><body>",
        esc(&report.policy)
    );
    let _ = write!(
        h,
        "<h1>Benchmark: {}</h1><p>seed {}, {} episodes per suite, {} run(s), noise {}</p>",
        esc(&report.policy),
        report.seed,
        report.episodes,
        report.runs,
        esc(&report.noise)
    );
    summary_table(&mut h, report);
    h.push_str("<p><img src=\"success_vs_threshold.png\" alt=\"success rate against the distance threshold\"></p>");
    let _ = write!(h, "<h2>Episodes ({})</h2>", episodes.len());
    for (i, e) in episodes.iter().enumerate() {
        episode(&mut h, e, i == 0);
    }
    let _ = write!(h, "<script>{SCRIPT}</script></body></html>");
    h
}

fn summary_table(h: &mut String, report: &Report) {
    h.push_str("<h2>Summary (mean of runs)</h2><table><tr><th>suite</th><th>episodes</th><th>task success %</th>");
    for d in SUCCESS_THRESHOLDS {
        let _ = write!(h, "<th>SR@{}</th>", threshold_key(d));
    }
    h.push_str("<th>NLA F1</th><th>view sim</th><th>collisions/ep</th><th>steps</th></tr>");
    for (suite, s) in &report.suites {
        let m = &s.mean;
        let _ = write!(
            h,
            "<tr><td class=\"t\">{}</td><td>{}</td><td>{:.1}</td>",
            esc(suite),
            m.episodes,
            100.0 * m.task_success
        );
        for d in SUCCESS_THRESHOLDS {
            let v = m.success_at.get(&threshold_key(d)).copied().unwrap_or(0.0);
            let _ = write!(h, "<td>{:.1}</td>", 100.0 * v);
        }
        let _ = write!(
            h,
            "<td>{:.3}</td><td>{}</td><td>{:.2}</td><td>{:.1}</td></tr>",
            m.nla_f1,
            crate::report::or_na(m.view_similarity, 3),
            m.collisions_per_episode,
            m.steps
        );
    }
    h.push_str("</table>");
}

fn episode(h: &mut String, e: &EpisodeView, open: bool) {
    let s = &e.summary;
    let success = s["outcome"]["task_success"].as_bool().unwrap_or(false);
    let dir = format!("episodes/{}/", url(&e.id));
    let _ = write!(
        h,
        "<details class=\"episode\" id=\"{}\"{}><summary><span class=\"{}\">{}</span> {} — {} steps</summary>",
        esc(&e.id),
        if open { " open" } else { "" },
        if success { "ok" } else { "bad" },
        if success { "success" } else { "failure" },
        esc(&e.id),
        e.steps.len()
    );
    let _ = write!(
        h,
        "<p><b>Instruction:</b> {}<br><b>End:</b> {} <b>Failures:</b> {}</p>",
        esc(&show(&s["instruction"])),
        esc(&show(&s["end"])),
        esc(&show(&s["failures"]))
    );
    h.push_str("<div class=\"row\">");
    if e.has_map {
        let _ = write!(
            h,
            "<img src=\"{dir}map.png\" alt=\"top-down map of {}\" width=\"360\">",
            esc(&e.id)
        );
    }
    if !e.frames.is_empty() {
        let names: Vec<String> = e.frames.iter().map(|f| url(f)).collect();
        let list = serde_json::to_string(&names).unwrap_or_else(|_| "[]".into());
        let _ = write!(
            h,
            "<div class=\"player\" data-dir=\"{dir}\" data-frames=\"{}\"><img class=\"big\" src=\"{dir}{}\" alt=\"camera frame\">\
             <button type=\"button\">play / pause</button> <input type=\"range\" min=\"0\" max=\"{}\" value=\"0\"> <span></span></div>",
            esc(&list),
            names[0],
            names.len() - 1
        );
    }
    if e.has_video {
        let _ = write!(
            h,
            "<figure><img src=\"{dir}episode.webp\" alt=\"video of {}\" width=\"320\"><figcaption>episode.webp</figcaption></figure>",
            esc(&e.id)
        );
    }
    h.push_str("</div>");
    if !e.frames.is_empty() {
        h.push_str("<div class=\"strip\">");
        for f in &e.frames {
            let _ = write!(
                h,
                "<img src=\"{dir}{}\" alt=\"{}\" loading=\"eager\">",
                url(f),
                esc(f)
            );
        }
        h.push_str("</div>");
    }
    steps_table(h, e);
    h.push_str("</details>");
}

fn steps_table(h: &mut String, e: &EpisodeView) {
    h.push_str(
        "<table><tr><th>step</th><th>model text</th><th>actions</th><th>stop</th><th>error</th><th>collisions</th><th>timings ms</th></tr>",
    );
    for (i, st) in e.steps.iter().take(MAX_STEPS_SHOWN).enumerate() {
        let timings = e
            .timings
            .iter()
            .find(|t| t["step"] == st["step"])
            .or_else(|| e.timings.get(i))
            .map(|t| timing_text(&t["timings"]))
            .unwrap_or_default();
        let _ = write!(
            h,
            "<tr><td>{}</td><td class=\"t\">{}</td><td class=\"t\">{}</td><td class=\"t\">{}</td><td class=\"t\">{}</td><td>{}</td><td class=\"t\">{}</td></tr>",
            esc(&show(&st["step"])),
            esc(&show(&st["raw"])),
            esc(&show(&st["actions"])),
            esc(&show(&st["stop"])),
            esc(&show(&st["error"])),
            esc(&show(&st["collisions"])),
            esc(&timings)
        );
    }
    h.push_str("</table>");
    if e.steps.len() > MAX_STEPS_SHOWN {
        let _ = write!(
            h,
            "<p>{} more steps in steps.jsonl</p>",
            e.steps.len() - MAX_STEPS_SHOWN
        );
    }
}

/// `name value` pairs of a step's timings object, in milliseconds.
fn timing_text(v: &serde_json::Value) -> String {
    match v.as_object() {
        Some(m) => m
            .iter()
            .map(|(k, v)| match v.as_f64() {
                Some(x) => format!("{k} {x:.1}"),
                None => format!("{k} {}", show(v)),
            })
            .collect::<Vec<_>>()
            .join(", "),
        None => show(v),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_from_the_model_cannot_break_out_of_the_page() {
        let evil = "</td><script>alert(1)</script>\"'&\u{1b}";
        let e = esc(evil);
        assert!(!e.contains('<') && !e.contains('>') && !e.contains('"') && !e.contains('\''));
        assert!(!e.contains('\u{1b}'));
        assert_eq!(url("a b/ü"), "a%20b%2F%C3%BC");
    }
}
