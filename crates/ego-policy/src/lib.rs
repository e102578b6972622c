//! Who decides: the Policy trait and the OpenAI-compatible HTTP backend.
