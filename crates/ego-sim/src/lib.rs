//! CPU simulator: scenes, renderer, G1-like body with collisions, the paper's task families and the oracle expert.
//!
//! - [`Scene`]: the documented, versioned scene JSON format.
//! - [`World`]: a scene with the body in it; [`World::step`] holds a velocity
//!   [`Segment`](ego_runtime::Segment) with collisions at 50 Hz,
//!   [`World::act`] runs a natural language action and records an [`Event`],
//!   [`World::render`] draws the head camera's view with a [`Renderer`].
//! - [`generate_episode`] / [`episodes`]: seeded task suites ([`Suite`]) with
//!   start and goal poses, instructions, reference NLAs and a [`SuccessRule`].
//! - [`NavGrid`]: the occupancy grid; geodesic distance and A*.
//! - [`Oracle`]: the privileged expert that emits the next actions from any state.
//! - [`SimIo`]: the world as the agent's body, camera and skills; decisions run
//!   through the runtime's executor ([`SimIo::execute`]), the same one a robot uses.
//! - [`PolicySpec`]: the policies a simulated episode can run (the oracle and
//!   the simulator's baselines, and every robot-usable policy).

mod body;
mod build;
mod bvh;
mod collide;
mod color;
mod error;
mod event;
mod geom;
mod gltf_export;
mod gltf_import;
mod grid;
mod mesh;
mod nla;
mod oracle;
mod policies;
mod raster;
mod render;
mod rollout;
mod scan;
mod scene;
mod sim_io;
mod suites;
mod task;
mod texture;
mod vlnce;
mod world;

pub use self::body::{BodyConfig, NoiseMode};
pub use self::collide::ObstacleSource;
pub use self::color::{PALETTE, parse_color};
pub use self::error::{Error, Result};
pub use self::event::{Event, EventKind};
pub use self::geom::{Pose, wrap_angle};
pub use self::gltf_export::export_glb;
pub use self::gltf_import::{
    GltfScene, MAX_GLTF_BYTES, MAX_GLTF_TRIANGLES, MAX_TEXTURE_BYTES, UpAxis, load_gltf,
};
pub use self::grid::{GRID_RESOLUTION, NavGrid, PathOptions};
pub use self::mesh::{FLAT, INDEX_MIN_TRIS, Mesh, Tri};
pub use self::nla::{HANDSHAKE_RANGE, OPERATE_RANGE, REACH, TALK_RANGE};
pub use self::oracle::{Oracle, OracleConfig};
pub use self::policies::PolicySpec;
pub use self::render::{Camera, Renderer, render_pose, save_png};
pub use self::rollout::{Rollout, rollout_oracle};
pub use self::scan::{
    FLOOR_TOLERANCE, MAX_LEVEL_M, MAX_SLOPE_DEG, STEP_HEIGHT, Scan, SceneScan, SharedScan,
};
pub use self::scene::{
    Bed, BoxItem, Chair, Door, Floor, Garment, Gender, Lamp, MAX_FLOOR_SIDE, MAX_FLOOR_TILES,
    MAX_SCENE_BYTES, MAX_SCENE_ITEMS, Object, Opening, Panel, Person, Posture, Region,
    SCENE_VERSION, Scene, Wall, object_size,
};
pub use self::sim_io::{SharedWorld, SimBody, SimCamera, SimIo, SimSkills, lock};
pub use self::suites::{episodes, generate_episode};
pub use self::task::{Episode, EventRule, PersonRule, SuccessRule, Suite, Verdict};
pub use self::texture::{MAX_TEXTURE_SIDE, NO_TEXTURE, Paint, Texture, Wrap, srgb_encode};
pub use self::vlnce::{
    MAX_GOAL_RADIUS_M, MAX_START_SHIFT, MAX_VLNCE_BYTES, MAX_VLNCE_EPISODES, VlnceEpisode,
    VlnceGoal, VlnceInfo, VlnceInstruction, VlnceScenes, habitat_rotation, habitat_to_world,
    habitat_yaw, read_vlnce, vlnce_json, world_to_habitat, write_vlnce,
};
pub use self::world::{Collision, MAX_SEGMENT_S, StepOutcome, World, WorldOptions};
pub use ego_rng::Rng;
