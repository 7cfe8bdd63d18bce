//! The tokio-modbus service of one connection: tokio-modbus's requests in, the device's
//! answers out.

use std::future::Future;
use std::pin::Pin;
use std::sync::mpsc::{SyncSender, TrySendError};
use std::sync::Arc;

use grasp_core::gripper::{ModbusException, ReadFunction, RegisterRequest, RegisterResponse};
use tokio::sync::oneshot;
use tokio_modbus::server::Service;
use tokio_modbus::{ExceptionCode, Request, Response, SlaveRequest};

use crate::device::{Job, Origin, Shared};

/// The answer of one request.
type Answer = Result<Response, ExceptionCode>;

/// One connection's service.
#[derive(Debug)]
pub struct GripperService {
    connection: u64,
    shared: Arc<Shared>,
    /// The stepped device thread's queue; `None` in real time.
    jobs: Option<SyncSender<Job>>,
}

impl GripperService {
    /// The service of connection number `connection`.
    pub fn new(connection: u64, shared: Arc<Shared>, jobs: Option<SyncSender<Job>>) -> Self {
        GripperService {
            connection,
            shared,
            jobs,
        }
    }
}

/// tokio-modbus's request as the device's, `None` for a function the device does not implement
/// (the frame guard answers those before they get here).
fn device_request(request: Request<'_>) -> Option<RegisterRequest> {
    match request {
        Request::ReadHoldingRegisters(address, quantity) => Some(RegisterRequest::Read {
            function: ReadFunction::Holding,
            address,
            quantity,
        }),
        Request::ReadInputRegisters(address, quantity) => Some(RegisterRequest::Read {
            function: ReadFunction::Input,
            address,
            quantity,
        }),
        Request::WriteMultipleRegisters(address, values) => Some(RegisterRequest::Write {
            address,
            values: values.into_owned(),
        }),
        _ => None,
    }
}

fn exception_code(e: ModbusException) -> ExceptionCode {
    ExceptionCode::new(e.code())
}

/// The device's answer as tokio-modbus's response to `request`.
fn response(
    request: &RegisterRequest,
    answer: Result<RegisterResponse, ModbusException>,
) -> Answer {
    match (request, answer) {
        (RegisterRequest::Read { function, .. }, Ok(RegisterResponse::Read(values))) => {
            Ok(match function {
                ReadFunction::Holding => Response::ReadHoldingRegisters(values),
                ReadFunction::Input => Response::ReadInputRegisters(values),
            })
        }
        (
            _,
            Ok(RegisterResponse::Written {
                address, quantity, ..
            }),
        ) => Ok(Response::WriteMultipleRegisters(address, quantity)),
        (_, Ok(RegisterResponse::Read(_))) => Err(ExceptionCode::ServerDeviceFailure),
        (_, Err(e)) => Err(exception_code(e)),
    }
}

impl Service for GripperService {
    type Request = SlaveRequest<'static>;
    type Response = Response;
    type Exception = ExceptionCode;
    type Future = Pin<Box<dyn Future<Output = Answer> + Send>>;

    fn call(&self, req: Self::Request) -> Self::Future {
        let counters = Arc::clone(&self.shared.counters);
        let Some(request) = device_request(req.request) else {
            counters.answered_by_guard();
            return Box::pin(std::future::ready(Err(ExceptionCode::IllegalFunction)));
        };
        counters.request();
        let origin = Origin {
            unit: req.slave,
            connection: self.connection,
        };
        let count = move |answer: Answer| {
            if answer.is_err() {
                counters.exception();
            }
            answer
        };
        match &self.jobs {
            None => {
                let answer = self
                    .shared
                    .lock()
                    .handle(&request, origin, &self.shared.counters);
                Box::pin(std::future::ready(count(response(&request, answer))))
            }
            Some(jobs) => {
                let (reply, answer) = oneshot::channel();
                let job = Job {
                    request: request.clone(),
                    origin,
                    reply,
                };
                let queued = match jobs.try_send(job) {
                    Ok(()) => Ok(()),
                    Err(TrySendError::Full(_)) => Err(ExceptionCode::ServerDeviceBusy),
                    Err(TrySendError::Disconnected(_)) => Err(ExceptionCode::ServerDeviceFailure),
                };
                Box::pin(async move {
                    let answer = match queued {
                        Err(e) => Err(e),
                        Ok(()) => {
                            // A device thread that ended without answering has stopped.
                            let answer = answer
                                .await
                                .unwrap_or(Err(ModbusException::ServerDeviceFailure));
                            response(&request, answer)
                        }
                    };
                    count(answer)
                })
            }
        }
    }
}
