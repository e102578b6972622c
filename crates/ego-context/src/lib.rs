//! EgoActing context: episode memory, frame sampling and resizing, the EgoActing sample and the prompt.
