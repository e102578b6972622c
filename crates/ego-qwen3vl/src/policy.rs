//! The `native` policy backend: EgoActing samples answered in-process by the engine.

use std::time::Instant;

use ego_context::{ImageOptions, Part, Prompt, Sample};
use ego_policy::{Decision, Policy};

use crate::engine::{Engine, GenerateOptions};
use crate::error::{Error, Result};
use crate::messages::{Content, Message};

/// A [`Policy`] that renders the sample with the EgoActing prompt into one user message
/// (text and images in order) and decides with the engine in this process.
#[derive(Debug)]
pub struct NativePolicy {
    engine: Engine,
    prompt: Prompt,
    images: ImageOptions,
    options: GenerateOptions,
    /// The episode's seed and the next decision step.
    episode_seed: u64,
    step: u64,
}

impl NativePolicy {
    /// A policy over `engine` with the bundled prompt, default image sizes and `options`
    /// (the paper samples at temperature 0.2).
    pub fn new(engine: Engine, options: GenerateOptions) -> Self {
        Self {
            engine,
            prompt: Prompt::default(),
            images: ImageOptions::default(),
            episode_seed: options.seed,
            options,
            step: 0,
        }
    }

    /// Replaces the prompt template.
    #[must_use]
    pub fn with_prompt(mut self, prompt: Prompt) -> Self {
        self.prompt = prompt;
        self
    }

    /// Replaces the image sizes.
    #[must_use]
    pub fn with_images(mut self, images: ImageOptions) -> Self {
        self.images = images;
        self
    }

    /// The engine, for timings and inspection.
    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    /// The sample as engine messages.
    pub fn messages(&self, sample: &Sample) -> ego_policy::Result<Vec<Message>> {
        sample_messages(sample, &self.prompt, &self.images).map_err(|e| match e {
            Error::Context(c) => ego_policy::Error::Context(c),
            other => self.failure(other),
        })
    }

    fn failure(&self, e: Error) -> ego_policy::Error {
        ego_policy::Error::Engine {
            model: self.engine.name().to_string(),
            source: Box::new(e),
        }
    }
}

/// An EgoActing sample as one user message for the engine: the prompt's text and image
/// parts in order, images at their slots' resolutions as the JPEGs that ego-context
/// prepares (what a server would receive). They stay encoded: the engine keys its vision
/// cache by their bytes and decodes only the frames it has not seen.
pub fn sample_messages(
    sample: &Sample,
    prompt: &Prompt,
    images: &ImageOptions,
) -> Result<Vec<Message>> {
    let parts = prompt.render_parts(sample, images)?;
    let content = parts
        .into_iter()
        .map(|p| match p {
            Part::Text(t) => Content::Text(t),
            Part::Image { image, .. } => Content::Encoded(image),
        })
        .collect();
    Ok(vec![Message::parts("user", content)])
}

impl Policy for NativePolicy {
    fn model(&self) -> &str {
        self.engine.name()
    }

    fn begin_episode(&mut self, seed: u64) {
        self.episode_seed = seed;
        self.step = 0;
    }

    fn decide(&mut self, sample: &Sample) -> ego_policy::Result<Decision> {
        let t0 = Instant::now();
        let messages = self.messages(sample)?;
        let build = t0.elapsed();
        let t1 = Instant::now();
        let options = GenerateOptions {
            seed: ego_rng::derive_seed(self.episode_seed, "step", self.step),
            ..self.options.clone()
        };
        self.step += 1;
        let g = self
            .engine
            .generate(&messages, &options)
            .map_err(|e| self.failure(e))?;
        Ok(Decision::from_text(
            self.engine.name(),
            g.text,
            build,
            t1.elapsed(),
            1,
        ))
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn native_policy_can_be_boxed_for_the_runner() {
        fn send<T: Send>() {}
        send::<super::NativePolicy>();
    }
}
