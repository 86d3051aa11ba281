//! The control channel between the sender and the receiver (a Unix stream
//! socket, outside every measured path), and the length-prefixed framing it
//! shares with the baseline transport.

use crate::cases::CaseSpec;
use crate::scheduling::SchedulingRequest;
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize, de::DeserializeOwned};
use std::io::{self, ErrorKind, Read, Write};
use std::os::unix::net::UnixStream;
use std::time::{Duration, Instant};

/// How long either side waits for the other on the control channel.
pub const CONTROL_TIMEOUT: Duration = Duration::from_secs(30);

/// Sender -> receiver.
#[derive(Debug, Serialize, Deserialize)]
pub enum ToReceiver {
    /// Sent first: pin / prioritise the receiving thread; answered by
    /// [`ToSender::Scheduled`].
    Schedule(SchedulingRequest),
    /// Set up for this case, say [`ToSender::Ready`], receive, report.
    Start(CaseSpec),
    /// No more cases: exit.
    Finish,
}

/// What the receiver saw in one case.
#[derive(Debug, Default, Serialize, Deserialize)]
pub struct CaseOutcome {
    /// (sequence, latency ns) of every message received, in arrival order.
    pub latencies: Vec<(u64, u64)>,
    /// Messages that failed the receipt checks.
    pub invalid: u64,
}

/// Receiver -> sender.
#[derive(Debug, Serialize, Deserialize)]
pub enum ToSender {
    /// What the receiver's scheduling request achieved.
    Scheduled(String),
    /// Ports are up: start sending.
    Ready,
    /// The case is over.
    Done(CaseOutcome),
    /// The case could not run.
    Failed(String),
}

/// Length-prefixed (u32 little-endian) frames read from a byte stream, with
/// one buffer reused for every frame.
#[derive(Debug, Default)]
pub struct FrameReader {
    buffer: Vec<u8>,
    filled: usize,
    frame_end: usize,
}

/// What [`FrameReader::next_frame`] found.
#[derive(Debug, PartialEq, Eq)]
pub enum Frame {
    /// A complete frame: read it with [`FrameReader::frame`].
    Ready,
    /// Nothing arrived for the idle timeout.
    Idle,
    /// The peer closed the stream.
    Closed,
}

impl FrameReader {
    /// Waits for the next frame. With `spin`, the stream is non-blocking and
    /// a read that would block is retried at once; without, reads block (the
    /// stream's read timeout bounds each).
    pub fn next_frame(
        &mut self,
        stream: &mut UnixStream,
        spin: bool,
        idle: Duration,
    ) -> io::Result<Frame> {
        self.discard_frame();
        let mut idle_since: Option<Instant> = None;
        loop {
            if self.filled >= 4 {
                let len = u32::from_le_bytes([
                    self.buffer[0],
                    self.buffer[1],
                    self.buffer[2],
                    self.buffer[3],
                ]) as usize;
                if self.filled >= 4 + len {
                    self.frame_end = 4 + len;
                    return Ok(Frame::Ready);
                }
                if self.buffer.len() < 4 + len {
                    self.buffer.resize(4 + len, 0);
                }
            }
            if self.buffer.len() - self.filled < 4096 {
                let grown = (self.buffer.len() * 2).max(64 * 1024);
                self.buffer.resize(grown, 0);
            }
            match stream.read(&mut self.buffer[self.filled..]) {
                Ok(0) => return Ok(Frame::Closed),
                Ok(n) => {
                    self.filled += n;
                    idle_since = None;
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    let since = *idle_since.get_or_insert_with(Instant::now);
                    if since.elapsed() >= idle {
                        return Ok(Frame::Idle);
                    }
                    if spin {
                        std::hint::spin_loop();
                    }
                }
                Err(e) => return Err(e),
            }
        }
    }

    /// The bytes of the frame [`FrameReader::next_frame`] found.
    pub fn frame(&self) -> &[u8] {
        self.buffer.get(4..self.frame_end).unwrap_or(&[])
    }

    fn discard_frame(&mut self) {
        if self.frame_end > 0 {
            self.buffer.copy_within(self.frame_end..self.filled, 0);
            self.filled -= self.frame_end;
            self.frame_end = 0;
        }
    }
}

/// Encodes `value` as one frame into `buffer` (reused: no allocation once
/// it is large enough).
pub fn encode_frame<T: Serialize + ?Sized>(value: &T, buffer: &mut Vec<u8>) -> Result<()> {
    buffer.clear();
    buffer.extend_from_slice(&[0; 4]);
    let mut buffer_taken =
        postcard::to_extend(value, std::mem::take(buffer)).context("postcard encoding failed")?;
    let len = u32::try_from(buffer_taken.len() - 4).context("frame over 4 GiB")?;
    buffer_taken[..4].copy_from_slice(&len.to_le_bytes());
    *buffer = buffer_taken;
    Ok(())
}

/// One end of the control channel.
#[derive(Debug)]
pub struct ControlChannel {
    stream: UnixStream,
    reader: FrameReader,
    buffer: Vec<u8>,
}

impl ControlChannel {
    /// Wraps a connected control stream.
    pub fn new(stream: UnixStream) -> Result<Self> {
        stream.set_nonblocking(false)?;
        stream.set_read_timeout(Some(CONTROL_TIMEOUT))?;
        Ok(Self {
            stream,
            reader: FrameReader::default(),
            buffer: Vec::new(),
        })
    }

    /// Sends one message.
    pub fn send<T: Serialize>(&mut self, message: &T) -> Result<()> {
        encode_frame(message, &mut self.buffer)?;
        self.stream
            .write_all(&self.buffer)
            .context("control channel write failed")
    }

    /// Waits for the receiver's report on the case just sent.
    pub fn receive_outcome(&mut self) -> Result<CaseOutcome> {
        match self.receive::<ToSender>()? {
            ToSender::Done(outcome) => Ok(outcome),
            ToSender::Failed(why) => bail!("{why}"),
            ToSender::Ready | ToSender::Scheduled(_) => bail!("receiver out of step"),
        }
    }

    /// Waits for one message.
    pub fn receive<T: DeserializeOwned>(&mut self) -> Result<T> {
        match self
            .reader
            .next_frame(&mut self.stream, false, CONTROL_TIMEOUT)?
        {
            Frame::Ready => {
                postcard::from_bytes(self.reader.frame()).context("malformed control message")
            }
            Frame::Idle => bail!("the other side said nothing for {CONTROL_TIMEOUT:?}"),
            Frame::Closed => bail!("the other side closed the control channel"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_survive_split_and_batched_writes() {
        let (mut writer, mut reader_end) = UnixStream::pair().unwrap();
        let mut buffer = Vec::new();
        let mut bytes = Vec::new();
        for n in [0u32, 7, 70_000] {
            encode_frame(&vec![n; n as usize % 1000 + (n as usize / 10)], &mut buffer).unwrap();
            bytes.extend_from_slice(&buffer);
        }
        let (first, rest) = bytes.split_at(3);
        writer.write_all(first).unwrap();
        writer.write_all(rest).unwrap();
        drop(writer);
        let mut reader = FrameReader::default();
        for n in [0u32, 7, 70_000] {
            let frame = reader
                .next_frame(&mut reader_end, false, Duration::from_secs(1))
                .unwrap();
            assert_eq!(frame, Frame::Ready);
            let decoded: Vec<u32> = postcard::from_bytes(reader.frame()).unwrap();
            assert_eq!(decoded, vec![n; n as usize % 1000 + (n as usize / 10)]);
        }
        let end = reader
            .next_frame(&mut reader_end, false, Duration::from_secs(1))
            .unwrap();
        assert_eq!(end, Frame::Closed);
    }

    #[test]
    fn a_silent_peer_is_idle_not_an_error() {
        let (_writer, mut reader_end) = UnixStream::pair().unwrap();
        reader_end.set_nonblocking(true).unwrap();
        let mut reader = FrameReader::default();
        let frame = reader
            .next_frame(&mut reader_end, true, Duration::from_millis(20))
            .unwrap();
        assert_eq!(frame, Frame::Idle);
    }
}
