//! Natural language actions acting on the world: resolving the named object,
//! fixture or person, checking reach and visibility, and recording an event.

use ego_action::Action;

use crate::collide::{Shape, person_extent};
use crate::event::{Event, EventKind};
use crate::render::View;
use crate::scene::{Object, Posture, object_size};
use crate::world::World;

/// How far in front of the body's surface a hand reaches, m.
pub const REACH: f64 = 0.6;
/// Farthest a person can be addressed by speech or a greeting, m.
pub const TALK_RANGE: f64 = 3.0;
/// Farthest a switch or door handle can be operated from, m (from the body's surface).
pub const OPERATE_RANGE: f64 = 0.8;
/// Farthest for a handshake, m (between the body's and the person's surfaces).
pub const HANDSHAKE_RANGE: f64 = 0.7;

const STOPWORDS: &[&str] = &[
    "the", "a", "an", "to", "on", "onto", "in", "into", "with", "of", "and", "me", "you", "your",
    "please", "him", "her", "them", "from", "at", "up", "pick", "grab", "grasp", "take", "get",
    "place", "put", "open", "close", "shut", "turn", "switch", "off", "point", "say", "hi",
    "hello", "wave", "shake", "hands", "hand", "nod", "confirm", "deny", "drop", "is", "who",
    "that", "person", "front", "this", "there", "here", "it",
];

fn words(text: &str) -> Vec<String> {
    text.to_ascii_lowercase()
        .split(|c: char| !c.is_ascii_alphanumeric() && c != '-')
        .filter(|w| !w.is_empty())
        .map(str::to_string)
        .collect()
}

fn content_words(text: &str) -> Vec<String> {
    words(text)
        .into_iter()
        .filter(|w| !STOPWORDS.contains(&w.as_str()))
        .collect()
}

/// Something an NLA can be directed at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Target {
    Object(usize),
    Box(usize),
    Person(usize),
    Lamp(usize),
    Door(usize),
    Chair(usize),
    Bed(usize),
    Panel(usize),
}

impl World {
    /// Runs one natural language action and records its event. Motions are
    /// not NLAs: they are recorded as failed `other` events (use [`World::step`]).
    pub fn act(&mut self, action: &Action) -> Event {
        let text = action.to_string();
        let lower = text.to_ascii_lowercase();
        let ev = match action {
            Action::Speech(s) => {
                let kind = if s.verb() == "ask" {
                    EventKind::Ask
                } else {
                    EventKind::Speak
                };
                let mut e = self.address(&text, "", kind, TALK_RANGE);
                e.utterance = Some(s.utterance().to_string());
                e
            }
            Action::Interaction(i) => match i.preset() {
                "say_hi" | "wave" => self.address(&text, &text, EventKind::Greet, TALK_RANGE),
                "shake_hands" => self.address(&text, &text, EventKind::ShakeHands, HANDSHAKE_RANGE),
                _ => self.address(&text, &text, EventKind::Gesture, TALK_RANGE),
            },
            Action::Manipulation(m) => self.manipulate(m.verb(), &text, &lower),
            Action::Motion(_) | Action::Stop => self.event(
                &text,
                EventKind::Other,
                None,
                false,
                "not a natural language action",
            ),
        };
        self.events.push(ev.clone());
        ev
    }

    fn event(
        &self,
        text: &str,
        kind: EventKind,
        target: Option<String>,
        ok: bool,
        detail: &str,
    ) -> Event {
        Event {
            t: self.time,
            action: text.to_string(),
            kind,
            target,
            ok,
            detail: detail.to_string(),
            utterance: None,
            at: [self.pose.x, self.pose.y, self.pose.yaw.to_degrees()],
        }
    }

    /// A manipulation by the keyword-table verb it starts with (typed by the
    /// parser; see `default_keywords.toml` in `ego-action`).
    fn manipulate(&mut self, verb: &str, text: &str, lower: &str) -> Event {
        let starts = |p: &[&str]| p.contains(&verb);
        if starts(&[
            "pick up", "pick", "grab", "grasp", "take", "get", "fetch", "lift",
        ]) {
            return self.pick(text);
        }
        if starts(&["place", "put", "set down", "release"]) {
            return self.place(text, lower);
        }
        if starts(&["drop"]) {
            return match self.held.take() {
                Some(h) => {
                    self.mesh_dirty_drop(&h);
                    self.event(
                        text,
                        EventKind::Drop,
                        Some(h),
                        true,
                        "dropped it on the floor",
                    )
                }
                None => self.event(text, EventKind::Drop, None, false, "holding nothing"),
            };
        }
        if starts(&["open"]) {
            return self.operate(text, EventKind::Open);
        }
        if starts(&["close", "shut"]) {
            return self.operate(text, EventKind::Close);
        }
        if starts(&["turn on", "switch on"]) {
            return self.operate(text, EventKind::SwitchOn);
        }
        if starts(&["turn off", "switch off"]) {
            return self.operate(text, EventKind::SwitchOff);
        }
        if starts(&["point", "point to", "point at"]) {
            let all = self.targets();
            return match self.resolve(text, &all) {
                Some(t) if self.visible(self.target_point(t)) => {
                    let n = self.target_name(t);
                    self.event(text, EventKind::Point, Some(n), true, "pointed at it")
                }
                Some(t) => {
                    let n = self.target_name(t);
                    self.event(text, EventKind::Point, Some(n), false, "not in view")
                }
                None => self.event(
                    text,
                    EventKind::Point,
                    None,
                    false,
                    "nothing in the scene matches",
                ),
            };
        }
        self.event(
            text,
            EventKind::Other,
            None,
            false,
            "the simulator has no effect for this manipulation",
        )
    }

    fn mesh_dirty_drop(&mut self, name: &str) {
        let (x, y) = self.front_point(0.1);
        let kind = name.split_whitespace().last().unwrap_or("box").to_string();
        self.scene.objects.push(Object {
            name: name.to_string(),
            kind,
            position: [x, y, 0.0],
            color: "grey".into(),
            size: None,
        });
        self.scene_changed();
    }

    /// The point `d` metres in front of the body's surface.
    fn front_point(&self, d: f64) -> (f64, f64) {
        let r = self.options.body.radius + d;
        (
            self.pose.x + r * self.pose.yaw.cos(),
            self.pose.y + r * self.pose.yaw.sin(),
        )
    }

    fn pick(&mut self, text: &str) -> Event {
        if let Some(h) = &self.held {
            let h = h.clone();
            return self.event(
                text,
                EventKind::Pick,
                None,
                false,
                &format!("already holding the {h}"),
            );
        }
        let objs: Vec<Target> = (0..self.scene.objects.len()).map(Target::Object).collect();
        let Some(t) = self.resolve(text, &objs) else {
            return self.event(
                text,
                EventKind::Pick,
                None,
                false,
                "no object in the scene matches",
            );
        };
        let Target::Object(i) = t else {
            return self.event(text, EventKind::Pick, None, false, "not an object");
        };
        let o = &self.scene.objects[i];
        let name = o.name.clone();
        let [ox, oy, oz] = o.position;
        let dist = self.pose.distance_to(ox, oy) - self.options.body.radius;
        let bearing = self.pose.bearing_to(ox, oy).abs();
        let (lo, hi) = self.reach_band();
        if dist > REACH || bearing > 60f64.to_radians() {
            return self.event(
                text,
                EventKind::Pick,
                Some(name),
                false,
                &format!("out of reach ({dist:.2} m in front of the body)"),
            );
        }
        if oz < lo || oz > hi {
            return self.event(
                text,
                EventKind::Pick,
                Some(name),
                false,
                &format!("at {oz:.2} m, outside the reachable height {lo:.2}..{hi:.2} m"),
            );
        }
        if !self.visible(self.target_point(t)) {
            return self.event(
                text,
                EventKind::Pick,
                Some(name),
                false,
                "not visible in the camera frame",
            );
        }
        self.scene.objects.remove(i);
        self.held = Some(name.clone());
        self.scene_changed();
        self.event(text, EventKind::Pick, Some(name), true, "picked up")
    }

    /// Heights (of an object's base) the hands reach at the current body height.
    pub fn reach_band(&self) -> (f64, f64) {
        (0.4 + self.pose.height, 1.5 + self.pose.height)
    }

    fn place(&mut self, text: &str, lower: &str) -> Event {
        let Some(held) = self.held.clone() else {
            return self.event(text, EventKind::Place, None, false, "holding nothing");
        };
        let surface_phrase = [" on ", " onto ", " in ", " into "]
            .iter()
            .find_map(|k| lower.find(k).map(|i| &text[i + k.len()..]))
            .unwrap_or("");
        let item_phrase = lower.split([' ']).skip(1).collect::<Vec<_>>().join(" ");
        let item_words = content_words(item_phrase.split(" on ").next().unwrap_or(""));
        let held_words = words(&held);
        if !item_words.is_empty() && !item_words.iter().any(|w| held_words.contains(w)) {
            return self.event(
                text,
                EventKind::Place,
                None,
                false,
                &format!("holding the {held}, not that"),
            );
        }
        let surfaces: Vec<Target> = (0..self.scene.boxes.len())
            .map(Target::Box)
            .chain((0..self.scene.beds.len()).map(Target::Bed))
            .chain((0..self.scene.chairs.len()).map(Target::Chair))
            .collect();
        let t = if surface_phrase.is_empty() {
            self.nearest(&surfaces)
        } else {
            self.resolve(surface_phrase, &surfaces)
        };
        let Some(t) = t else {
            return self.event(
                text,
                EventKind::Place,
                None,
                false,
                "no surface in the scene matches",
            );
        };
        let name = self.target_name(t);
        let (shape, top) = self.surface(t);
        let (fx, fy) = self.front_point(0.0);
        let gap = shape.distance(fx, fy);
        if gap > REACH {
            return self.event(
                text,
                EventKind::Place,
                Some(name),
                false,
                &format!("out of reach ({gap:.2} m from the body's front)"),
            );
        }
        let (lo, hi) = self.reach_band();
        if top < lo - 0.2 || top > hi {
            return self.event(
                text,
                EventKind::Place,
                Some(name),
                false,
                &format!("surface at {top:.2} m is outside the reachable height"),
            );
        }
        // The spot: straight ahead, 0.1 m inside the surface's near edge.
        let (mut px, mut py) = (fx, fy);
        for _ in 0..40 {
            if shape.distance(px, py) <= -0.08 {
                break;
            }
            px += 0.02 * self.pose.yaw.cos();
            py += 0.02 * self.pose.yaw.sin();
        }
        if !self.visible([px, py, top]) {
            return self.event(
                text,
                EventKind::Place,
                Some(name),
                false,
                "the spot is not visible in the camera frame",
            );
        }
        let kind = Self::scene_kind_of(&held);
        self.scene.objects.push(Object {
            name: held.clone(),
            kind,
            position: [px, py, top],
            color: "grey".into(),
            size: None,
        });
        self.held = None;
        self.scene_changed();
        let mut e = self.event(
            text,
            EventKind::Place,
            Some(name),
            true,
            &format!("placed the {held}"),
        );
        e.utterance = None;
        e
    }

    fn scene_kind_of(held: &str) -> String {
        for k in [
            "pen holder",
            "apple",
            "bottle",
            "cup",
            "mug",
            "book",
            "phone",
            "controller",
            "banana",
            "flowers",
            "plate",
            "orange",
        ] {
            if held.contains(k) {
                return k.to_string();
            }
        }
        "box".into()
    }

    fn surface(&self, t: Target) -> (Shape, f64) {
        let sc = &self.scene;
        match t {
            Target::Box(i) => {
                let b = &sc.boxes[i];
                (
                    Shape::rect(
                        b.center[0],
                        b.center[1],
                        b.size[0],
                        b.size[1],
                        b.yaw_deg.to_radians(),
                    ),
                    b.center[2] + b.size[2] / 2.0,
                )
            }
            Target::Bed(i) => {
                let b = &sc.beds[i];
                (
                    Shape::rect(
                        b.center[0],
                        b.center[1],
                        b.size[0],
                        b.size[1],
                        b.yaw_deg.to_radians(),
                    ),
                    0.5,
                )
            }
            Target::Chair(i) => {
                let c = &sc.chairs[i];
                (
                    Shape::rect(
                        c.position[0],
                        c.position[1],
                        0.44,
                        0.44,
                        c.yaw_deg.to_radians(),
                    ),
                    0.46,
                )
            }
            _ => {
                let [x, y, z] = self.target_point(t);
                (
                    Shape::Circle {
                        cx: x,
                        cy: y,
                        r: 0.05,
                    },
                    z,
                )
            }
        }
    }

    fn operate(&mut self, text: &str, kind: EventKind) -> Event {
        let open_close = matches!(kind, EventKind::Open | EventKind::Close);
        let mut cands: Vec<Target> = Vec::new();
        for (i, b) in self.scene.boxes.iter().enumerate() {
            if (open_close && b.open.is_some()) || (!open_close && b.on.is_some()) {
                cands.push(Target::Box(i));
            }
        }
        if open_close {
            cands.extend((0..self.scene.doors.len()).map(Target::Door));
        } else {
            cands.extend((0..self.scene.lamps.len()).map(Target::Lamp));
        }
        let Some(t) = self.resolve(text, &cands) else {
            return self.event(text, kind, None, false, "nothing that can do that matches");
        };
        let name = self.target_name(t);
        let (shape, _) = self.surface_or_point(t);
        let gap = shape.distance(self.pose.x, self.pose.y) - self.options.body.radius;
        if gap > OPERATE_RANGE {
            return self.event(
                text,
                kind,
                Some(name),
                false,
                &format!("too far ({gap:.2} m away)"),
            );
        }
        if !self.visible(self.target_point(t)) {
            return self.event(
                text,
                kind,
                Some(name),
                false,
                "not visible in the camera frame",
            );
        }
        let want = matches!(kind, EventKind::Open | EventKind::SwitchOn);
        let changed = match t {
            Target::Box(i) => {
                let b = &mut self.scene.boxes[i];
                let slot = if open_close { &mut b.open } else { &mut b.on };
                let was = *slot;
                *slot = Some(want);
                was != Some(want)
            }
            Target::Door(i) => {
                if !want && self.door_blocked_by_body(i) {
                    return self.event(
                        text,
                        kind,
                        Some(name),
                        false,
                        "the body stands in the doorway",
                    );
                }
                let d = &mut self.scene.doors[i];
                let was = d.open;
                d.open = want;
                was != want
            }
            Target::Lamp(i) => {
                let l = &mut self.scene.lamps[i];
                let was = l.on;
                l.on = want;
                was != want
            }
            _ => false,
        };
        self.scene_changed();
        let detail = if changed {
            "done"
        } else {
            "already in that state"
        };
        self.event(text, kind, Some(name), true, detail)
    }

    fn door_blocked_by_body(&self, i: usize) -> bool {
        let d = &self.scene.doors[i];
        let w = &self.scene.walls[d.wall];
        let o = &w.openings[d.opening];
        let (cx, cy, yaw) =
            crate::collide::wall_frame(&self.scene, d.wall, o.offset, o.offset + o.width);
        Shape::rect(cx, cy, o.width, w.thickness, yaw).distance(self.pose.x, self.pose.y)
            < self.options.body.radius
    }

    fn surface_or_point(&self, t: Target) -> (Shape, f64) {
        match t {
            Target::Box(_) | Target::Bed(_) | Target::Chair(_) => self.surface(t),
            Target::Door(i) => {
                let d = &self.scene.doors[i];
                let w = &self.scene.walls[d.wall];
                let o = &w.openings[d.opening];
                let (cx, cy, yaw) =
                    crate::collide::wall_frame(&self.scene, d.wall, o.offset, o.offset + o.width);
                (Shape::rect(cx, cy, o.width, w.thickness, yaw), 1.0)
            }
            _ => {
                let [x, y, z] = self.target_point(t);
                (
                    Shape::Circle {
                        cx: x,
                        cy: y,
                        r: 0.1,
                    },
                    z,
                )
            }
        }
    }

    /// A speech or gesture directed at a person: the one the phrase describes
    /// (by gender, clothing, accessories, posture), or else the visible
    /// person nearest the centre of view.
    fn address(&mut self, text: &str, phrase: &str, kind: EventKind, range: f64) -> Event {
        let people: Vec<Target> = (0..self.scene.people.len()).map(Target::Person).collect();
        let described = if content_words(phrase).is_empty() {
            None
        } else {
            self.resolve(phrase, &people)
        };
        let target = described.or_else(|| {
            people
                .iter()
                .copied()
                .filter(|t| self.visible(self.target_point(*t)))
                .min_by(|a, b| {
                    let pa = self.target_point(*a);
                    let pb = self.target_point(*b);
                    self.pose
                        .bearing_to(pa[0], pa[1])
                        .abs()
                        .total_cmp(&self.pose.bearing_to(pb[0], pb[1]).abs())
                })
        });
        let Some(t) = target else {
            return self.event(text, kind, None, false, "no person in view");
        };
        let Target::Person(i) = t else {
            return self.event(text, kind, None, false, "not a person");
        };
        let p = &self.scene.people[i];
        let name = p.name.clone();
        let (pr, _) = person_extent(p.posture);
        let gap =
            self.pose.distance_to(p.position[0], p.position[1]) - pr - self.options.body.radius;
        if gap > range {
            return self.event(
                text,
                kind,
                Some(name),
                false,
                &format!("too far from them ({gap:.2} m)"),
            );
        }
        if !self.visible(self.target_point(t)) {
            return self.event(text, kind, Some(name), false, "they are not in view");
        }
        self.event(text, kind, Some(name), true, "addressed them")
    }

    fn targets(&self) -> Vec<Target> {
        let sc = &self.scene;
        let mut v: Vec<Target> = (0..sc.objects.len()).map(Target::Object).collect();
        v.extend((0..sc.boxes.len()).map(Target::Box));
        v.extend((0..sc.people.len()).map(Target::Person));
        v.extend((0..sc.lamps.len()).map(Target::Lamp));
        v.extend((0..sc.doors.len()).map(Target::Door));
        v.extend((0..sc.chairs.len()).map(Target::Chair));
        v.extend((0..sc.beds.len()).map(Target::Bed));
        v.extend((0..sc.windows.len() + sc.paintings.len()).map(Target::Panel));
        v
    }

    /// Words that describe a target.
    fn descriptor(&self, t: Target) -> Vec<String> {
        let sc = &self.scene;
        let mut s = match t {
            Target::Object(i) => {
                let o = &sc.objects[i];
                format!("{} {} {}", o.name, o.kind, o.color)
            }
            Target::Box(i) => {
                let b = &sc.boxes[i];
                format!("{} {} {}", b.name, b.kind, b.color)
            }
            Target::Person(i) => {
                let p = &sc.people[i];
                let mut d = format!(
                    "{} {} {} {} {}",
                    p.name,
                    p.gender.noun(),
                    p.top,
                    p.top_kind.word(),
                    p.bottom
                );
                d.push_str(if p.gender == crate::scene::Gender::Man {
                    " boy guy gentleman male"
                } else {
                    " girl lady female"
                });
                if let Some(h) = &p.hat {
                    d.push_str(" hat cap ");
                    d.push_str(h);
                }
                if p.mask {
                    d.push_str(" mask");
                }
                if p.glasses {
                    d.push_str(" glasses");
                }
                d.push_str(match p.posture {
                    Posture::Standing => " standing",
                    Posture::Squatting => " squatting crouching",
                    Posture::HandOnHead => " touching head",
                    Posture::OpenPalm => " open palm",
                });
                d
            }
            Target::Lamp(i) => format!("{} lamp light", sc.lamps[i].name),
            Target::Door(i) => format!("{} door", sc.doors[i].name),
            Target::Chair(i) => format!("{} chair seat {}", sc.chairs[i].name, sc.chairs[i].color),
            Target::Bed(i) => format!("{} bed", sc.beds[i].name),
            Target::Panel(i) => {
                let nw = sc.windows.len();
                if i < nw {
                    format!("{} window", sc.windows[i].name)
                } else {
                    format!("{} painting picture", sc.paintings[i - nw].name)
                }
            }
        };
        s.push(' ');
        words(&s)
    }

    /// The best match of the phrase's content words; ties go to the nearest.
    fn resolve(&self, phrase: &str, cands: &[Target]) -> Option<Target> {
        let want = content_words(phrase);
        let mut best: Option<(usize, f64, Target)> = None;
        for &t in cands {
            let d = self.descriptor(t);
            let score = want.iter().filter(|w| d.contains(w)).count();
            if score == 0 {
                continue;
            }
            let p = self.target_point(t);
            let dist = self.pose.distance_to(p[0], p[1]);
            let better = match best {
                None => true,
                Some((s, bd, _)) => score > s || (score == s && dist < bd),
            };
            if better {
                best = Some((score, dist, t));
            }
        }
        best.map(|b| b.2)
    }

    fn nearest(&self, cands: &[Target]) -> Option<Target> {
        cands.iter().copied().min_by(|a, b| {
            let (sa, _) = self.surface(*a);
            let (sb, _) = self.surface(*b);
            sa.distance(self.pose.x, self.pose.y)
                .total_cmp(&sb.distance(self.pose.x, self.pose.y))
        })
    }

    fn target_name(&self, t: Target) -> String {
        let sc = &self.scene;
        match t {
            Target::Object(i) => sc.objects[i].name.clone(),
            Target::Box(i) => sc.boxes[i].name.clone(),
            Target::Person(i) => sc.people[i].name.clone(),
            Target::Lamp(i) => sc.lamps[i].name.clone(),
            Target::Door(i) => sc.doors[i].name.clone(),
            Target::Chair(i) => sc.chairs[i].name.clone(),
            Target::Bed(i) => sc.beds[i].name.clone(),
            Target::Panel(i) => {
                let nw = sc.windows.len();
                if i < nw {
                    sc.windows[i].name.clone()
                } else {
                    sc.paintings[i - nw].name.clone()
                }
            }
        }
    }

    /// A representative 3-D point of a target (for visibility).
    fn target_point(&self, t: Target) -> [f64; 3] {
        let sc = &self.scene;
        match t {
            Target::Object(i) => {
                let o = &sc.objects[i];
                let s = o.size.unwrap_or_else(|| object_size(&o.kind));
                [o.position[0], o.position[1], o.position[2] + s[2] / 2.0]
            }
            Target::Box(i) => {
                let b = &sc.boxes[i];
                let (x, y) =
                    self.nearest_on_rect(b.center[0], b.center[1], b.size[0], b.size[1], b.yaw_deg);
                [x, y, b.center[2] + b.size[2] / 2.0 - 0.01]
            }
            Target::Person(i) => {
                let p = &sc.people[i];
                let z = if p.posture == Posture::Squatting {
                    0.8
                } else {
                    1.2
                };
                [p.position[0], p.position[1], z]
            }
            Target::Lamp(i) => [
                sc.lamps[i].position[0],
                sc.lamps[i].position[1],
                sc.lamps[i].height - 0.15,
            ],
            Target::Door(i) => {
                let d = &sc.doors[i];
                let o = &sc.walls[d.wall].openings[d.opening];
                let (cx, cy, _) =
                    crate::collide::wall_frame(sc, d.wall, o.offset, o.offset + o.width);
                // The panel at eye level (or its top, under a low lintel).
                let eye = self.options.body.camera_height + self.pose.height;
                [cx, cy, eye.min(o.height - 0.05)]
            }
            Target::Chair(i) => [sc.chairs[i].position[0], sc.chairs[i].position[1], 0.5],
            Target::Bed(i) => {
                let b = &sc.beds[i];
                let (x, y) =
                    self.nearest_on_rect(b.center[0], b.center[1], b.size[0], b.size[1], b.yaw_deg);
                [x, y, 0.5]
            }
            Target::Panel(i) => {
                let nw = sc.windows.len();
                if i < nw {
                    sc.windows[i].center
                } else {
                    sc.paintings[i - nw].center
                }
            }
        }
    }

    /// The point of a rectangle's footprint nearest the body, 2 cm inside.
    fn nearest_on_rect(&self, cx: f64, cy: f64, sx: f64, sy: f64, yaw_deg: f64) -> (f64, f64) {
        let (s, c) = yaw_deg.to_radians().sin_cos();
        let (dx, dy) = (self.pose.x - cx, self.pose.y - cy);
        let lx = (dx * c + dy * s).clamp(-(sx / 2.0 - 0.02).max(0.0), (sx / 2.0 - 0.02).max(0.0));
        let ly = (-dx * s + dy * c).clamp(-(sy / 2.0 - 0.02).max(0.0), (sy / 2.0 - 0.02).max(0.0));
        (cx + lx * c - ly * s, cy + lx * s + ly * c)
    }

    /// Whether a world point is inside the camera frame and not hidden
    /// behind a wall, door or tall furniture.
    pub fn visible(&self, p: [f64; 3]) -> bool {
        let view = View::new(&self.pose, &self.options.body);
        let c = view.to_camera(p);
        if c[2] <= 0.05 {
            return false;
        }
        let cam = &self.options.camera;
        let f = cam.focal();
        let u = f * c[0] / c[2];
        let v = f * c[1] / c[2];
        if u.abs() > f64::from(cam.width) / 2.0 || v.abs() > f64::from(cam.height) / 2.0 {
            return false;
        }
        // Line of sight in 5 cm steps, ignoring the last 35 cm near the target
        // (the target's own body).
        let e = view.eye;
        let len = (p[0] - e[0]).hypot(p[1] - e[1]);
        let steps = (len / 0.05) as usize;
        for k in 1..steps {
            let s = k as f64 / steps as f64;
            if (1.0 - s) * len < 0.35 {
                break;
            }
            let (x, y, z) = (
                e[0] + (p[0] - e[0]) * s,
                e[1] + (p[1] - e[1]) * s,
                e[2] + (p[2] - e[2]) * s,
            );
            for o in &self.obstacles.list {
                if z >= o.z0 && z <= o.z1 && o.shape.distance(x, y) < 0.0 {
                    return false;
                }
            }
        }
        true
    }
}
