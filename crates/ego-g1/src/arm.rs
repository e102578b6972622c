//! The arms and hands GR00T drives, behind [`ArmHand`], and the manipulation
//! skill that runs the observe → infer → execute loop.

use ego_runtime::{Camera, SkillOutcome, StopHandle};

use crate::error::{Error, Result};
use crate::gr00t::{ActionChunk, G1DataConfig, Gr00tClient, Observation};
use crate::skills::Manipulator;

/// Arm and hand joints: their state, and execution of action chunks.
pub trait ArmHand: Send {
    /// Joint positions per state key, in the data config's order.
    fn state(&mut self) -> Result<Vec<Vec<f64>>>;
    /// Executes one chunk (16 rows per key) and returns when it is done. Once `stop` is
    /// raised it returns an error, the arms holding where they are (the G1's driver reads
    /// the stop every 10 ms, engaging too); the caller then [`ArmHand::finish`]es.
    fn execute(&mut self, chunk: &ActionChunk, stop: Option<&StopHandle>) -> Result<()>;
    /// Ends a manipulation: hands the arms back (the G1's walking controller).
    fn finish(&mut self) -> Result<()> {
        Ok(())
    }
}

/// Records chunks and holds a fixed state (tests, dry runs).
#[derive(Debug, Default, Clone)]
pub struct RecordingArm {
    /// The state reported.
    pub state: Vec<Vec<f64>>,
    /// The chunks executed.
    pub chunks: Vec<ActionChunk>,
    /// How many times [`ArmHand::finish`] was called.
    pub finished: usize,
}

impl ArmHand for RecordingArm {
    fn state(&mut self) -> Result<Vec<Vec<f64>>> {
        Ok(self.state.clone())
    }
    fn execute(&mut self, chunk: &ActionChunk, stop: Option<&StopHandle>) -> Result<()> {
        if let Some(cause) = stop.and_then(StopHandle::cause) {
            return Err(Error::Arm {
                message: format!("stopped before the chunk: {cause}"),
            });
        }
        self.chunks.push(chunk.clone());
        Ok(())
    }
    fn finish(&mut self) -> Result<()> {
        self.finished += 1;
        Ok(())
    }
}

/// Manipulation by GR00T: `chunks` rounds of frame + state → action chunk → arms.
pub struct Gr00tManipulator<A: ArmHand> {
    client: Gr00tClient,
    config: G1DataConfig,
    camera: Box<dyn Camera>,
    arm: A,
    chunks: usize,
    stop: Option<StopHandle>,
}

impl<A: ArmHand> Gr00tManipulator<A> {
    /// Runs `chunks` action chunks per manipulation command.
    pub fn new(
        client: Gr00tClient,
        config: G1DataConfig,
        camera: Box<dyn Camera>,
        arm: A,
        chunks: usize,
    ) -> Gr00tManipulator<A> {
        Gr00tManipulator {
            client,
            config,
            camera,
            arm,
            chunks,
            stop: None,
        }
    }

    /// Ends a manipulation once `stop` is raised (the body's stop handle: an operator's
    /// stop, Ctrl-C): before its next chunk, and within the chunk that is playing (see
    /// [`ArmHand::execute`]); the arms are released as after any end.
    #[must_use]
    pub fn with_stop(mut self, stop: StopHandle) -> Gr00tManipulator<A> {
        self.stop = Some(stop);
        self
    }

    /// The arm interface (tests read what it got).
    pub fn arm(&self) -> &A {
        &self.arm
    }

    /// The client.
    pub fn client(&self) -> &Gr00tClient {
        &self.client
    }
}

impl<A: ArmHand> Gr00tManipulator<A> {
    fn chunks(&mut self, task: &str) -> Result<()> {
        for i in 0..self.chunks {
            self.check_stop(i)?;
            let frame = self.camera.capture().map_err(|e| Error::Gr00t {
                endpoint: "camera".into(),
                message: e.to_string(),
            })?;
            let obs = Observation {
                image: (*frame.image).clone(),
                state: self.arm.state()?,
                task: task.to_string(),
            };
            let chunk = self.client.get_action(&self.config, &obs)?;
            // Again: a stop raised while the server thought ends it before the chunk plays.
            self.check_stop(i)?;
            tracing::debug!(chunk = i, "GR00T action chunk");
            self.arm.execute(&chunk, self.stop.as_ref())?;
        }
        Ok(())
    }

    /// An error once the stop is raised, `done` chunks in.
    fn check_stop(&self, done: usize) -> Result<()> {
        match self.stop.as_ref().and_then(StopHandle::cause) {
            Some(cause) => Err(Error::Gr00t {
                endpoint: "stop".into(),
                message: format!("stopped after {done} of {} chunks: {cause}", self.chunks),
            }),
            None => Ok(()),
        }
    }
}

impl<A: ArmHand> Manipulator for Gr00tManipulator<A> {
    fn run(&mut self, task: &str) -> Result<SkillOutcome> {
        let ran = self.chunks(task);
        // The arms go back to the walking controller whether or not the chunks ran.
        let released = self.arm.finish();
        ran?;
        released?;
        Ok(SkillOutcome::ok(format!(
            "GR00T ran {} action chunks",
            self.chunks
        )))
    }
}
