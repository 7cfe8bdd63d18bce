//! The frame guard: what stands between a client's socket and tokio-modbus's codec.
//!
//! tokio-modbus decodes Modbus TCP well, but a request it cannot decode (an FC16 whose byte
//! count disagrees with its quantity, a function code it does not know the layout of, a
//! function code of 0x80 or more) ends the connection, and it waits for a frame or a write for
//! as long as the client likes. A device answers such requests with an exception and keeps
//! the connection; and a server that many clients share cannot let one of them hold a
//! connection slot with half a frame. So the guard, an `AsyncRead + AsyncWrite` wrapper of the
//! socket handed to tokio-modbus as its transport:
//!
//! - splits the stream into MBAP frames itself, at most [`MAX_ADU_LEN`] bytes each (the Modbus
//!   TCP limit), closing the connection on a frame that is not Modbus TCP (protocol id not 0,
//!   length field out of 2..=254);
//! - checks each frame's PDU with [`RegisterRequest::from_pdu`]: a request the device does
//!   not implement or a malformed one is answered here with its exception response; only
//!   well-formed FC03, FC04 and FC16 requests reach tokio-modbus, one whole frame at a time;
//! - closes the connection when a started frame is not complete within the frame timeout, when
//!   no request comes within the idle timeout, or when the client does not take a response
//!   within the write timeout.
//!
//! tokio-modbus serves a connection strictly one request after the other (it reads the next
//! request only once the previous response is sent), and the guard hands it the next frame only
//! when it asks, so the responses the guard writes itself stay in request order. What a
//! connection holds is bounded: one frame buffer and one pending exception response.

use std::future::Future;
use std::io;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;

use grasp_core::gripper::RegisterRequest;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::time::{Instant, Sleep};

use crate::stats::Counters;

/// Length of the MBAP header: transaction id, protocol id, length, unit id.
pub const MBAP_HEADER_LEN: usize = 7;
/// Longest Modbus TCP frame: the MBAP header and a PDU of 253 bytes.
pub const MAX_ADU_LEN: usize = MBAP_HEADER_LEN + grasp_core::gripper::modbus::MAX_PDU_LEN;

/// How long a connection may wait on its client.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timeouts {
    /// Longest wait for the first byte of the next request.
    pub idle: Duration,
    /// Longest time from the first byte of a frame to its last.
    pub frame: Duration,
    /// Longest time a response may wait for the client to take it.
    pub write: Duration,
}

/// What the guard waits for on the read side (which timeout runs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Wait {
    /// Between requests.
    Idle,
    /// Inside a frame.
    Frame,
}

/// Whether `frame` (bytes received so far, at least 6) starts a Modbus TCP frame; its total
/// length if so.
fn frame_len(frame: &[u8]) -> io::Result<usize> {
    let protocol = u16::from_be_bytes([frame[2], frame[3]]);
    let length = usize::from(u16::from_be_bytes([frame[4], frame[5]]));
    if protocol != 0 {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("MBAP protocol id {protocol}, expected 0 (Modbus)"),
        ));
    }
    if !(2..=MAX_ADU_LEN - 6).contains(&length) {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("MBAP length {length}, allowed 2..={}", MAX_ADU_LEN - 6),
        ));
    }
    Ok(6 + length)
}

/// A client connection's socket as tokio-modbus sees it (module docs).
pub struct FrameGuard<S> {
    inner: S,
    timeouts: Timeouts,
    buf: Box<[u8; MAX_ADU_LEN]>,
    filled: usize,
    /// Bytes at the front of `buf` that form a checked frame still to hand to the codec.
    pass: usize,
    /// An exception response the guard answers itself, and how much of it is written.
    reply: Option<([u8; 9], usize)>,
    wait: Option<Wait>,
    read_timer: Pin<Box<Sleep>>,
    write_timer: Option<Pin<Box<Sleep>>>,
    counters: Arc<Counters>,
    /// Whether the guard holds the connection's slot (given back when it is dropped).
    slot: bool,
}

impl<S> Drop for FrameGuard<S> {
    fn drop(&mut self) {
        if self.slot {
            self.counters.close();
        }
    }
}

impl<S> std::fmt::Debug for FrameGuard<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrameGuard")
            .field("filled", &self.filled)
            .field("pass", &self.pass)
            .finish_non_exhaustive()
    }
}

impl<S: AsyncRead + AsyncWrite + Unpin> FrameGuard<S> {
    /// The guard of `inner`, counting what it answers and why it closes in `counters`.
    pub fn new(inner: S, timeouts: Timeouts, counters: Arc<Counters>) -> Self {
        FrameGuard {
            inner,
            timeouts,
            buf: Box::new([0; MAX_ADU_LEN]),
            filled: 0,
            pass: 0,
            reply: None,
            wait: None,
            read_timer: Box::pin(tokio::time::sleep(timeouts.idle)),
            write_timer: None,
            counters,
            slot: false,
        }
    }

    /// Makes the guard hold the connection slot taken with [`Counters::open`]: it is given
    /// back when the guard (and with it the connection) is dropped.
    pub fn holding_slot(mut self) -> Self {
        self.slot = true;
        self
    }

    /// Starts the timer of `wait` unless it already runs.
    fn arm(&mut self, wait: Wait) {
        if self.wait != Some(wait) {
            self.wait = Some(wait);
            let limit = match wait {
                Wait::Idle => self.timeouts.idle,
                Wait::Frame => self.timeouts.frame,
            };
            self.read_timer.as_mut().reset(Instant::now() + limit);
        }
    }

    /// An error for a client that made a timer run out.
    fn timed_out(&self, what: &str) -> io::Error {
        self.counters.timed_out();
        io::Error::new(io::ErrorKind::TimedOut, format!("{what} timed out"))
    }

    /// Polls a pending write against the write timeout.
    fn write_pending(&mut self, cx: &mut Context<'_>) -> io::Result<()> {
        let limit = self.timeouts.write;
        let timer = self
            .write_timer
            .get_or_insert_with(|| Box::pin(tokio::time::sleep(limit)));
        if timer.as_mut().poll(cx).is_ready() {
            return Err(self.timed_out("writing the response"));
        }
        Ok(())
    }

    /// Writes what is left of the guard's own reply.
    fn poll_reply(&mut self, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        while let Some((bytes, written)) = self.reply {
            match Pin::new(&mut self.inner).poll_write(cx, &bytes[written..]) {
                Poll::Ready(Ok(0)) => return Poll::Ready(Err(io::ErrorKind::WriteZero.into())),
                Poll::Ready(Ok(n)) => {
                    self.write_timer = None;
                    let written = written + n;
                    self.reply = (written < bytes.len()).then_some((bytes, written));
                }
                Poll::Ready(Err(e)) => return Poll::Ready(Err(e)),
                Poll::Pending => {
                    self.write_pending(cx)?;
                    return Poll::Pending;
                }
            }
        }
        Poll::Ready(Ok(()))
    }

    /// Takes the first `n` bytes off the buffer.
    fn consume(&mut self, n: usize) {
        self.buf.copy_within(n..self.filled, 0);
        self.filled -= n;
    }

    /// Checks the frame at the front of the buffer, if it is complete: a request for
    /// tokio-modbus is marked to pass, any other gets its exception reply queued. `Ok(false)`:
    /// the frame is not complete yet.
    fn check_frame(&mut self) -> io::Result<bool> {
        if self.filled < 6 {
            return Ok(false);
        }
        let total = frame_len(&self.buf[..self.filled]).inspect_err(|_| {
            self.counters.malformed();
        })?;
        if self.filled < total {
            return Ok(false);
        }
        match RegisterRequest::from_pdu(&self.buf[MBAP_HEADER_LEN..total]) {
            Ok(_) => self.pass = total,
            Err(exception) => {
                let [function, code] = exception.response_pdu(self.buf[MBAP_HEADER_LEN]);
                let b = &self.buf;
                let reply = [b[0], b[1], 0, 0, 0, 3, b[6], function, code];
                self.reply = Some((reply, 0));
                self.counters.answered_by_guard();
                self.consume(total);
            }
        }
        Ok(true)
    }
}

impl<S: AsyncRead + AsyncWrite + Unpin> AsyncRead for FrameGuard<S> {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        out: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        loop {
            if this.poll_reply(cx)?.is_pending() {
                return Poll::Pending;
            }
            if this.pass > 0 {
                let n = this.pass.min(out.remaining());
                out.put_slice(&this.buf[..n]);
                this.pass -= n;
                this.consume(n);
                // The codec serves the request before it reads again: the idle wait starts
                // when it does.
                this.wait = None;
                return Poll::Ready(Ok(()));
            }
            if this.check_frame()? {
                continue;
            }
            let mut space = ReadBuf::new(&mut this.buf[this.filled..]);
            match Pin::new(&mut this.inner).poll_read(cx, &mut space) {
                Poll::Ready(Ok(())) => {
                    let n = space.filled().len();
                    if n == 0 {
                        // The client closed; a partial frame is dropped with the connection.
                        return Poll::Ready(Ok(()));
                    }
                    this.filled += n;
                    this.arm(Wait::Frame);
                }
                Poll::Ready(Err(e)) => return Poll::Ready(Err(e)),
                Poll::Pending => {
                    let wait = if this.filled == 0 {
                        Wait::Idle
                    } else {
                        Wait::Frame
                    };
                    this.arm(wait);
                    if this.read_timer.as_mut().poll(cx).is_ready() {
                        let what = match wait {
                            Wait::Idle => "waiting for a request",
                            Wait::Frame => "receiving a frame",
                        };
                        return Poll::Ready(Err(this.timed_out(what)));
                    }
                    return Poll::Pending;
                }
            }
        }
    }
}

impl<S: AsyncRead + AsyncWrite + Unpin> AsyncWrite for FrameGuard<S> {
    fn poll_write(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        data: &[u8],
    ) -> Poll<io::Result<usize>> {
        let this = self.get_mut();
        match Pin::new(&mut this.inner).poll_write(cx, data) {
            Poll::Pending => {
                this.write_pending(cx)?;
                Poll::Pending
            }
            ready => {
                this.write_timer = None;
                ready
            }
        }
    }

    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        match Pin::new(&mut this.inner).poll_flush(cx) {
            Poll::Pending => {
                this.write_pending(cx)?;
                Poll::Pending
            }
            ready => {
                this.write_timer = None;
                ready
            }
        }
    }

    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().inner).poll_shutdown(cx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tokio::io::{AsyncReadExt, AsyncWriteExt};

    fn timeouts() -> Timeouts {
        Timeouts {
            idle: Duration::from_secs(5),
            frame: Duration::from_millis(200),
            write: Duration::from_secs(1),
        }
    }

    fn runtime() -> tokio::runtime::Runtime {
        tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("a runtime")
    }

    /// Reads what the guard hands on (one frame per read) until `n` bytes came.
    async fn passed<S: AsyncRead + AsyncWrite + Unpin>(
        guard: &mut FrameGuard<S>,
        n: usize,
    ) -> Vec<u8> {
        let mut got = vec![0; n];
        guard.read_exact(&mut got).await.expect("frames pass");
        got
    }

    #[test]
    fn good_frames_pass_whole_and_bad_ones_are_answered_in_order() {
        runtime().block_on(async {
            let (mut client, server) = tokio::io::duplex(1024);
            let counters = Arc::new(Counters::default());
            let mut guard = FrameGuard::new(server, timeouts(), Arc::clone(&counters));
            let read = [0x00, 0x01, 0, 0, 0, 6, 0x09, 0x04, 0x00, 0x00, 0x00, 0x08];
            // FC16 of one register with a byte count of 4: illegal data value.
            let bad = [0x00, 0x02, 0, 0, 0, 9, 0x01, 0x10, 0, 0, 0, 1, 4, 0, 0];
            let unknown = [0x00, 0x03, 0, 0, 0, 2, 0xFF, 0x2B];
            // Sent in one piece, split across frames.
            let mut all = read.to_vec();
            all.extend_from_slice(&bad);
            all.extend_from_slice(&unknown);
            all.extend_from_slice(&read);
            client.write_all(&all[..10]).await.expect("write");
            client.write_all(&all[10..]).await.expect("write");
            assert_eq!(passed(&mut guard, read.len()).await, read);
            assert_eq!(passed(&mut guard, read.len()).await, read);
            let mut replies = [0u8; 18];
            client.read_exact(&mut replies).await.expect("replies");
            assert_eq!(
                replies,
                [
                    0x00, 0x02, 0, 0, 0, 3, 0x01, 0x90, 0x03, //
                    0x00, 0x03, 0, 0, 0, 3, 0xFF, 0xAB, 0x01
                ]
            );
            assert_eq!(counters.snapshot().answered_by_guard, 2);
        });
    }

    #[test]
    fn non_modbus_frames_and_stalled_frames_close() {
        runtime().block_on(async {
            let (mut client, server) = tokio::io::duplex(1024);
            let mut guard = FrameGuard::new(server, timeouts(), Arc::new(Counters::default()));
            client
                .write_all(&[0, 1, 0, 7, 0, 6, 1, 3, 0, 0, 0, 1])
                .await
                .expect("write");
            let mut byte = [0u8; 1];
            let e = guard.read(&mut byte).await.expect_err("protocol id 7");
            assert_eq!(e.kind(), io::ErrorKind::InvalidData);

            let (mut client, server) = tokio::io::duplex(1024);
            let mut guard = FrameGuard::new(server, timeouts(), Arc::new(Counters::default()));
            client.write_all(&[0, 1, 0, 0, 1, 0]).await.expect("write");
            let e = guard.read(&mut byte).await.expect_err("length 256");
            assert_eq!(e.kind(), io::ErrorKind::InvalidData);

            let (mut client, server) = tokio::io::duplex(1024);
            let counters = Arc::new(Counters::default());
            let mut guard = FrameGuard::new(server, timeouts(), Arc::clone(&counters));
            client
                .write_all(&[0, 1, 0, 0, 0, 6, 1])
                .await
                .expect("write");
            let e = guard.read(&mut byte).await.expect_err("half a frame");
            assert_eq!(e.kind(), io::ErrorKind::TimedOut);
            assert_eq!(counters.snapshot().closed_timed_out, 1);
        });
    }

    #[test]
    fn a_client_that_does_not_read_is_closed() {
        runtime().block_on(async {
            let (_client, server) = tokio::io::duplex(64);
            let mut guard = FrameGuard::new(server, timeouts(), Arc::new(Counters::default()));
            let e = guard
                .write_all(&[0u8; 4096])
                .await
                .expect_err("the pipe fills");
            assert_eq!(e.kind(), io::ErrorKind::TimedOut);
        });
    }
}
