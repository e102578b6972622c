//! VLN-CE (R2R) episodes in habitat-lab's layout, as simulator episodes on
//! scanned scenes.
//!
//! The file (`.json` or `.json.gz`): `{"episodes": [{"episode_id",
//! "scene_id", "start_position": [x, y, z], "start_rotation": [x, y, z, w],
//! "goals": [{"position": [x, y, z], "radius"}], "instruction":
//! {"instruction_text"}, "reference_path": [[x, y, z], ...], "info":
//! {"geodesic_distance"}}, ...]}` (other fields are ignored). Positions are in
//! Habitat's frame, y up, the agent looking along −z at the identity
//! rotation; [`habitat_to_world`] maps them to the project's z-up frame as the
//! glTF loader maps the scene, (x, y, z) → (x, −z, y). `scene_id` is a path
//! under the scenes folder (`mp3d/<scan>/<scan>.glb`).
//!
//! An episode becomes a [`Suite::Vln`] episode: the scene is the scan of the
//! storey the start stands on (its height is the level), the goal is the
//! first goal's position facing along the last leg of the reference path,
//! and success is ending inside the square inscribed in the goal's radius
//! (default 3 m, R2R's). The benchmark's success@d uses the geodesic distance
//! on the scan's navigation grid, as the paper's table does.

use std::collections::{BTreeMap, HashMap};
use std::io::Read;
use std::path::{Component, Path, PathBuf};
use std::sync::Arc;

use serde::Deserialize;

use crate::body::BodyConfig;
use crate::error::{Error, Result};
use crate::geom::Pose;
use crate::gltf_import::UpAxis;
use crate::scan::Scan;
use crate::scene::{Region, Scene};
use crate::task::{Episode, SuccessRule, Suite};

/// Largest episodes file read, bytes (also after decompression).
pub const MAX_VLNCE_BYTES: u64 = 1 << 30;
/// Most episodes a file may hold.
pub const MAX_VLNCE_EPISODES: usize = 1_000_000;
/// R2R's success radius, m, for goals without one.
const DEFAULT_RADIUS: f64 = 3.0;

/// One episode as the file has it (Habitat's frame).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct VlnceEpisode {
    /// The id (a number or a string in the file).
    #[serde(deserialize_with = "id_string")]
    pub episode_id: String,
    /// The scene's path under the scenes folder.
    pub scene_id: String,
    /// Start position (x, y, z), y up.
    pub start_position: [f64; 3],
    /// Start rotation quaternion (x, y, z, w).
    pub start_rotation: [f64; 4],
    /// Goals; the first is used.
    pub goals: Vec<VlnceGoal>,
    /// The instruction.
    pub instruction: VlnceInstruction,
    /// The reference path, start to goal.
    #[serde(default)]
    pub reference_path: Vec<[f64; 3]>,
    /// Extra information (the geodesic distance).
    #[serde(default)]
    pub info: Option<VlnceInfo>,
}

/// A goal.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct VlnceGoal {
    /// Position (x, y, z), y up.
    pub position: [f64; 3],
    /// Success radius, m.
    #[serde(default)]
    pub radius: Option<f64>,
}

/// The instruction object.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct VlnceInstruction {
    /// The text.
    pub instruction_text: String,
}

/// The `info` object.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct VlnceInfo {
    /// Geodesic distance from start to goal in Habitat, m.
    #[serde(default)]
    pub geodesic_distance: Option<f64>,
}

fn id_string<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<String, D::Error> {
    Ok(match serde_json::Value::deserialize(d)? {
        serde_json::Value::String(s) => s,
        other => other.to_string(),
    })
}

#[derive(Deserialize)]
struct EpisodesFile {
    episodes: Vec<VlnceEpisode>,
}

/// Habitat's y-up (x, y, z) in the project's z-up frame: (x, −z, y).
pub fn habitat_to_world(p: [f64; 3]) -> [f64; 3] {
    [p[0], -p[2], p[1]]
}

/// The heading (yaw, counter-clockwise from +x, radians) of an agent with
/// Habitat rotation `q` = (x, y, z, w): its −z axis in the project's frame.
pub fn habitat_yaw(q: [f64; 4]) -> f64 {
    let [x, y, z, w] = q;
    // −(third column of the rotation matrix): where the local −z points.
    let f = [
        -2.0 * (x * z + w * y),
        -2.0 * (y * z - w * x),
        -(1.0 - 2.0 * (x * x + y * y)),
    ];
    let g = habitat_to_world(f);
    g[1].atan2(g[0])
}

/// The Habitat rotation (x, y, z, w) of an upright agent with heading `yaw`.
pub fn habitat_rotation(yaw: f64) -> [f64; 4] {
    let phi = yaw - std::f64::consts::FRAC_PI_2;
    [0.0, (phi / 2.0).sin(), 0.0, (phi / 2.0).cos()]
}

/// Reads an episodes file (`.json`, or `.json.gz`), bounded in size and count.
pub fn read_vlnce(path: &Path) -> Result<Vec<VlnceEpisode>> {
    let fail = |message: String| Error::Scene {
        origin: path.display().to_string(),
        message,
    };
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let mut text = String::new();
    let gz = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gz"));
    let limited: Box<dyn Read> = if gz {
        Box::new(flate2::read::GzDecoder::new(file).take(MAX_VLNCE_BYTES + 1))
    } else {
        Box::new(file.take(MAX_VLNCE_BYTES + 1))
    };
    let mut limited = limited;
    limited
        .read_to_string(&mut text)
        .map_err(|e| fail(format!("cannot read the episodes: {e}")))?;
    if text.len() as u64 > MAX_VLNCE_BYTES {
        return Err(fail(format!(
            "more than {MAX_VLNCE_BYTES} bytes of episodes"
        )));
    }
    let parsed: EpisodesFile =
        serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_str(&text))
            .map_err(|e| fail(e.to_string()))?;
    if parsed.episodes.len() > MAX_VLNCE_EPISODES {
        return Err(fail(format!("more than {MAX_VLNCE_EPISODES} episodes")));
    }
    let mut seen = std::collections::HashMap::new();
    for (i, e) in parsed.episodes.iter().enumerate() {
        let id = e.episode_id.escape_debug();
        check(e).map_err(|m| fail(format!("episodes[{i}] (id {id}): {m}")))?;
        // Each episode's results go to a folder named by its id: two with one id
        // would write over each other.
        if let Some(first) = seen.insert(e.episode_id.as_str(), i) {
            return Err(fail(format!(
                "episodes[{first}] and episodes[{i}] have the same episode_id `{id}`"
            )));
        }
    }
    Ok(parsed.episodes)
}

/// Longest episode id, bytes (R2R's are numbers; a folder name must stay short).
const MAX_EPISODE_ID_BYTES: usize = 128;

fn check(e: &VlnceEpisode) -> std::result::Result<(), String> {
    // The id names the episode's results folder (`episodes/vlnce-<id>`).
    let id = &e.episode_id;
    if id.is_empty()
        || id.len() > MAX_EPISODE_ID_BYTES
        || id.starts_with('.')
        || !id
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
    {
        return Err(format!(
            "episode_id must be 1 to {MAX_EPISODE_ID_BYTES} letters, digits, `-`, `_` or `.` \
             (not first): it names the episode's results folder"
        ));
    }
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    if !finite(&e.start_position) || !finite(&e.start_rotation) {
        return Err("start_position and start_rotation must be finite".into());
    }
    // A zero quaternion has no heading: it silently meant facing +y.
    if e.start_rotation.iter().map(|q| q * q).sum::<f64>() < 1e-12 {
        return Err("start_rotation is the zero quaternion".into());
    }
    let Some(g) = e.goals.first() else {
        return Err("goals: needs at least one".into());
    };
    // A radius of 1e308 made every end a success.
    if !finite(&g.position)
        || g.radius
            .is_some_and(|r| !(r.is_finite() && r > 0.0 && r <= MAX_GOAL_RADIUS_M))
    {
        return Err(format!(
            "goals[0]: position must be finite, radius in (0, {MAX_GOAL_RADIUS_M}] m"
        ));
    }
    if e.reference_path.iter().any(|p| !finite(p)) {
        return Err("reference_path: points must be finite".into());
    }
    if e.instruction.instruction_text.trim().is_empty() {
        return Err("instruction.instruction_text: empty".into());
    }
    let p = Path::new(&e.scene_id);
    if e.scene_id.is_empty()
        || p.components()
            .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return Err(format!(
            "scene_id `{}` must be a relative path inside the scenes folder",
            e.scene_id
        ));
    }
    Ok(())
}

/// Largest goal radius an episode may give, metres (R2R's success radius is 3 m).
pub const MAX_GOAL_RADIUS_M: f64 = 100.0;

/// Scans of the scenes folder, loaded once per scene and storey.
#[derive(Debug)]
pub struct VlnceScenes {
    dir: PathBuf,
    body: BodyConfig,
    cache: HashMap<(String, i64), Arc<Scan>>,
}

impl VlnceScenes {
    /// Scenes under `dir` (Habitat's `data/scene_datasets`).
    pub fn new(dir: &Path) -> VlnceScenes {
        VlnceScenes {
            dir: dir.to_path_buf(),
            body: BodyConfig::default(),
            cache: HashMap::new(),
        }
    }

    /// Scans loaded so far (one per scene and storey).
    pub fn scans_loaded(&self) -> usize {
        self.cache.len()
    }

    /// The simulator episode of `e` (`index`: its place in the run's order).
    pub fn episode(&mut self, e: &VlnceEpisode, index: usize) -> Result<Episode> {
        let start = habitat_to_world(e.start_position);
        let level = start[2];
        // Storeys are told apart at 5 cm; the scene by its path's components, so
        // `s//x.glb` and `./s/x.glb` are the scan of `s/x.glb`, not another load of it.
        let name: PathBuf = Path::new(&e.scene_id)
            .components()
            .filter(|c| matches!(c, Component::Normal(_)))
            .collect();
        let key = (
            name.to_string_lossy().into_owned(),
            (level * 20.0).round() as i64,
        );
        let scan = if let Some(s) = self.cache.get(&key) {
            Arc::clone(s)
        } else {
            let file = self.dir.join(&e.scene_id);
            let s = Scan::load(&file, UpAxis::Y, level, &self.body)?;
            self.cache.insert(key, Arc::clone(&s));
            s
        };
        let scene = Scene::around_scan(scan, &e.scene_id, UpAxis::Y, level);
        let mut episode = to_episode(e, index, scene, level);
        free_start(&mut episode, &self.body)?;
        Ok(episode)
    }
}

/// Farthest a start is moved onto free floor, m.
pub const MAX_START_SHIFT: f64 = 0.5;

/// Moves the start onto the nearest free floor within [`MAX_START_SHIFT`]
/// (5 cm rings, 16 directions) when the derived obstacles cover it: Habitat
/// starts on its navigation mesh, which this derivation approximates
/// conservatively. The shift is recorded in `meta.start_shift_m`.
fn free_start(e: &mut Episode, body: &BodyConfig) -> Result<()> {
    let options = crate::world::WorldOptions {
        body: *body,
        ..crate::world::WorldOptions::default()
    };
    let fits = |x: f64, y: f64, e: &Episode| {
        let mut p = e.start;
        p.x = x;
        p.y = y;
        crate::world::World::new(e.scene.clone(), p, options).is_ok()
    };
    let (x0, y0) = (e.start.x, e.start.y);
    if fits(x0, y0, e) {
        return Ok(());
    }
    for ring in 1..=(MAX_START_SHIFT / 0.05).round() as usize {
        let r = ring as f64 * 0.05;
        for k in 0..16 {
            let a = f64::from(k) * std::f64::consts::TAU / 16.0;
            let (x, y) = (x0 + r * a.cos(), y0 + r * a.sin());
            if fits(x, y, e) {
                e.start.x = x;
                e.start.y = y;
                e.meta.insert("start_shift_m".into(), format!("{r:.2}"));
                return Ok(());
            }
        }
    }
    Err(Error::Episode {
        id: e.id.clone(),
        message: format!(
            "no free floor within {MAX_START_SHIFT} m of the start ({x0:.2}, {y0:.2}) in the scan's derived obstacles"
        ),
    })
}

impl VlnceScenes {
    /// The episode without loading its scene: the scene names the scan but
    /// holds none, so a world refuses it. For job lists whose other entries
    /// run elsewhere (shards).
    pub fn placeholder(e: &VlnceEpisode, index: usize) -> Episode {
        let start = habitat_to_world(e.start_position);
        let mut scene = Scene::empty(
            [start[0] - 1.0, start[1] - 1.0],
            [start[0] + 1.0, start[1] + 1.0],
        );
        scene.scan = Some(crate::scan::SceneScan {
            file: e.scene_id.clone(),
            up: UpAxis::Y,
            level: start[2],
            loaded: None,
        });
        to_episode(e, index, scene, start[2])
    }
}

fn to_episode(e: &VlnceEpisode, index: usize, scene: Scene, level: f64) -> Episode {
    let start = habitat_to_world(e.start_position);
    let goal_h = e.goals.first().map_or(e.start_position, |g| g.position);
    let goal = habitat_to_world(goal_h);
    // Face along the last leg of the reference path (or from start to goal).
    let path: Vec<[f64; 3]> = e
        .reference_path
        .iter()
        .map(|p| habitat_to_world(*p))
        .collect();
    let from = path
        .iter()
        .rev()
        .find(|p| (p[0] - goal[0]).hypot(p[1] - goal[1]) > 0.2)
        .copied()
        .unwrap_or(start);
    let goal_yaw = (goal[1] - from[1]).atan2(goal[0] - from[0]);
    let radius = e
        .goals
        .first()
        .and_then(|g| g.radius)
        .unwrap_or(DEFAULT_RADIUS);
    let half = radius / std::f64::consts::SQRT_2;
    let mut meta = BTreeMap::new();
    meta.insert("task".to_string(), "vlnce".to_string());
    meta.insert("episode_id".to_string(), e.episode_id.clone());
    meta.insert("scene_id".to_string(), e.scene_id.clone());
    meta.insert("level".to_string(), format!("{level:.3}"));
    if let Some(d) = e.info.as_ref().and_then(|i| i.geodesic_distance) {
        meta.insert("habitat_geodesic_distance".to_string(), format!("{d:.3}"));
    }
    Episode {
        id: format!("vlnce-{}", e.episode_id),
        suite: Suite::Vln,
        seed: 0,
        index,
        scene,
        start: Pose::new(start[0], start[1], habitat_yaw(e.start_rotation)),
        instruction: e.instruction.instruction_text.trim().to_string(),
        goal: Pose::new(goal[0], goal[1], goal_yaw),
        reference_nla: String::new(),
        held: None,
        rule: SuccessRule {
            person: None,
            event: None,
            region: Some(Region {
                name: "goal".into(),
                min: [goal[0] - half, goal[1] - half],
                max: [goal[0] + half, goal[1] + half],
            }),
            max_collisions: None,
        },
        meta,
    }
}

/// The project's z-up (x, y, z) in Habitat's y-up frame: (x, z, −y).
pub fn world_to_habitat(p: [f64; 3]) -> [f64; 3] {
    [p[0], p[2], -p[1]]
}

/// A simulator episode as a VLN-CE episode object on scene `scene_id` (the
/// episode's scene exported there as glTF): its start and goal on the floor,
/// the straight start-to-goal reference path, success within `radius`.
pub fn vlnce_json(e: &Episode, scene_id: &str, radius: f64) -> serde_json::Value {
    let start = world_to_habitat([e.start.x, e.start.y, 0.0]);
    let goal = world_to_habitat([e.goal.x, e.goal.y, 0.0]);
    serde_json::json!({
        "episode_id": e.id,
        "trajectory_id": e.index,
        "scene_id": scene_id,
        "start_position": start,
        "start_rotation": habitat_rotation(e.start.yaw),
        "goals": [{"position": goal, "radius": radius}],
        "instruction": {"instruction_text": e.instruction},
        "reference_path": [start, goal],
        "info": {"geodesic_distance": e.start.distance_to(e.goal.x, e.goal.y)}
    })
}

/// Writes episode objects as a VLN-CE episodes file (gzipped when the name
/// ends in `.gz`).
pub fn write_vlnce(path: &Path, episodes: &[serde_json::Value]) -> Result<()> {
    use std::io::Write as _;
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let body = serde_json::to_vec(&serde_json::json!({ "episodes": episodes }))
        .map_err(|e| io(std::io::Error::other(e)))?;
    let file = std::fs::File::create(path).map_err(io)?;
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gz"))
    {
        let mut gz = flate2::write::GzEncoder::new(file, flate2::Compression::default());
        gz.write_all(&body).map_err(io)?;
        gz.finish().map_err(io)?;
    } else {
        let mut f = file;
        f.write_all(&body).map_err(io)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regression_a_zero_rotation_or_a_huge_radius_is_refused() {
        let e = crate::generate_episode(crate::Suite::Vln, 4, 0).unwrap();
        let good = vlnce_json(&e, "s.glb", 1.0);
        let parse =
            |v: &serde_json::Value| -> VlnceEpisode { serde_json::from_value(v.clone()).unwrap() };
        assert!(check(&parse(&good)).is_ok());
        let mut v = good.clone();
        v["start_rotation"] = serde_json::json!([0.0, 0.0, 0.0, 0.0]);
        assert!(check(&parse(&v)).unwrap_err().contains("zero quaternion"));
        for r in [1e308, 100.5, 0.0] {
            let mut v = good.clone();
            v["goals"][0]["radius"] = serde_json::json!(r);
            assert!(
                check(&parse(&v))
                    .unwrap_err()
                    .contains("radius in (0, 100] m"),
                "{r}"
            );
        }
        let mut v = good.clone();
        v["goals"][0]["radius"] = serde_json::json!(100.0);
        assert!(check(&parse(&v)).is_ok());
    }

    #[test]
    fn rotations_and_headings_round_trip_and_identity_looks_along_plus_y() {
        assert!((habitat_yaw([0.0, 0.0, 0.0, 1.0]) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        for deg in [-170.0, -90.0, -30.0, 0.0, 45.0, 120.0, 179.0] {
            let yaw = f64::to_radians(deg);
            let back = habitat_yaw(habitat_rotation(yaw));
            let d = crate::geom::wrap_angle(back - yaw);
            assert!(d.abs() < 1e-9, "{deg}: {}", back.to_degrees());
        }
        // Habitat's (1, 0.5, -2) is 2 m ahead (+y here), 0.5 m up.
        let p = habitat_to_world([1.0, 0.5, -2.0]);
        assert!(
            (p[0] - 1.0).abs() + (p[1] - 2.0).abs() + (p[2] - 0.5).abs() < 1e-12,
            "{p:?}"
        );
        let q = world_to_habitat(p);
        assert!(
            (q[0] - 1.0).abs() + (q[1] - 0.5).abs() + (q[2] + 2.0).abs() < 1e-12,
            "{q:?}"
        );
    }
}
