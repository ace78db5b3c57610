//! Raw `extern "C"` declarations for the parts of liblcm 1.3.1 parsurg uses (`lcm/lcm.h`). Only
//! `transport.rs` calls these; everything else goes through its safe wrapper. (Event logs are read and
//! written in Rust: `eventlog.rs`.)

use std::ffi::{c_char, c_int, c_uint, c_void};

/// Opaque `lcm_t`.
#[repr(C)]
pub struct LcmT {
    _private: [u8; 0],
}

/// Opaque `lcm_subscription_t`.
#[repr(C)]
pub struct LcmSubscriptionT {
    _private: [u8; 0],
}

/// `lcm_recv_buf_t`: one received message, valid only during the callback.
#[repr(C)]
pub struct LcmRecvBufT {
    pub data: *mut c_void,
    pub data_size: u32,
    pub recv_utime: i64,
    pub lcm: *mut LcmT,
}

/// `lcm_msg_handler_t`.
pub type LcmMsgHandlerT =
    unsafe extern "C" fn(rbuf: *const LcmRecvBufT, channel: *const c_char, user_data: *mut c_void);

/// The largest message liblcm accepts (`LCM_MAX_MESSAGE_SIZE`).
pub const LCM_MAX_MESSAGE_SIZE: usize = 1 << 28;
/// The longest channel name liblcm accepts (`LCM_MAX_CHANNEL_NAME_LENGTH`).
pub const LCM_MAX_CHANNEL_NAME_LENGTH: usize = 63;

#[link(name = "lcm")]
extern "C" {
    pub fn lcm_create(provider: *const c_char) -> *mut LcmT;
    pub fn lcm_destroy(lcm: *mut LcmT);
    pub fn lcm_get_fileno(lcm: *mut LcmT) -> c_int;
    pub fn lcm_subscribe(
        lcm: *mut LcmT,
        channel: *const c_char,
        handler: LcmMsgHandlerT,
        userdata: *mut c_void,
    ) -> *mut LcmSubscriptionT;
    pub fn lcm_unsubscribe(lcm: *mut LcmT, handler: *mut LcmSubscriptionT) -> c_int;
    pub fn lcm_subscription_set_queue_capacity(
        handler: *mut LcmSubscriptionT,
        num_messages: c_int,
    ) -> c_int;
    pub fn lcm_publish(
        lcm: *mut LcmT,
        channel: *const c_char,
        data: *const c_void,
        datalen: c_uint,
    ) -> c_int;
    pub fn lcm_handle_timeout(lcm: *mut LcmT, timeout_millis: c_int) -> c_int;
}
