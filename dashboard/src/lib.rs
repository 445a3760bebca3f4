//! The live view of a run in the browser (docs/dashboard.md): one page, a
//! WebSocket that streams frames at [`feed::FRAME_RATE_HZ`], and engage and
//! park controls and a change of the washout's gains behind a token.
//!
//! The control loop hands frames over through a triple buffer ([`feed`]): it
//! never waits, locks or allocates for the dashboard, and the stream drops
//! frames a slow page had no time for.

pub mod feed;
pub mod frame;
pub mod playback;
pub mod serve_feed;
pub mod server;
pub mod token;
pub mod tuning;

pub use feed::{FrameReader, FrameWriter, LockstepFeed, TickContext, frame_channel};
pub use frame::{Engagement, Frame, RunDescription};
pub use serve_feed::ServeFeed;
pub use server::{Controls, Dashboard, PlaybackRequest, ServerOptions};
pub use tuning::Tuning;
