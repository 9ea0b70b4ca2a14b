//! What the desktop window and the page's canvas share, both being winit
//! windows: the egui state on them, how an event reaches egui and the app
//! (keys that steer the dog, shortcuts), and the key maps.

use std::sync::Arc;

use controller::Key;
use winit::event::{ElementState, WindowEvent};
use winit::keyboard::{KeyCode, PhysicalKey};

use crate::app::{App, Shortcut};
use crate::camera_rig::CameraPreset;

/// The window (a canvas on the web), shared with the GPU surface.
pub type WindowHandle = Arc<winit::window::Window>;

/// The open window: what egui reads from it and writes back to it.
pub struct Window {
    pub(super) handle: WindowHandle,
    egui: egui_winit::State,
}

impl Window {
    /// egui on `handle`, textures up to `max_texture` pixels a side.
    pub(super) fn new(handle: WindowHandle, ctx: &egui::Context, max_texture: usize) -> Window {
        let egui = egui_winit::State::new(
            ctx.clone(),
            egui::ViewportId::ROOT,
            &handle,
            Some(handle.scale_factor() as f32),
            None,
            Some(max_texture),
        );
        Window { handle, egui }
    }

    /// This frame's egui input (events, size, time, clipboard pastes).
    pub fn take_input(&mut self) -> egui::RawInput {
        self.egui.take_egui_input(&self.handle)
    }

    /// egui's requests of the platform: clipboard copies, the cursor, IME.
    pub fn handle_output(&mut self, output: egui::PlatformOutput) {
        self.egui.handle_platform_output(&self.handle, output);
    }

    pub fn is_minimized(&self) -> bool {
        self.handle.is_minimized() == Some(true)
    }

    /// Hands `event` to egui, then its keys to `app` (steering, shortcuts).
    /// Typing into a text field must not steer the dog; releases always pass.
    pub(super) fn on_event(&mut self, app: &mut App, event: &WindowEvent) {
        let response = self.egui.on_window_event(&self.handle, event);
        let WindowEvent::KeyboardInput { event: key, .. } = event else { return };
        let PhysicalKey::Code(code) = key.physical_key else { return };
        let typing = response.consumed || app.egui_ctx().egui_wants_keyboard_input();
        let pressed = key.state == ElementState::Pressed;
        if (!pressed || !typing)
            && let Some(k) = map_key(code)
        {
            app.set_key(k, pressed);
        }
        if pressed
            && !key.repeat
            && !typing
            && let Some(s) = shortcut(code)
        {
            app.shortcut(s);
        }
    }
}

/// Esc shows the user's dog; 1–4 choose a camera preset, C the next one.
fn shortcut(code: KeyCode) -> Option<Shortcut> {
    Some(match code {
        KeyCode::Escape => Shortcut::YourDog,
        KeyCode::Digit1 => Shortcut::Camera(CameraPreset::Follow),
        KeyCode::Digit2 => Shortcut::Camera(CameraPreset::Side),
        KeyCode::Digit3 => Shortcut::Camera(CameraPreset::Top),
        KeyCode::Digit4 => Shortcut::Camera(CameraPreset::Free),
        KeyCode::KeyC => Shortcut::NextCamera,
        _ => return None,
    })
}

/// The keys that steer the user's dog.
fn map_key(code: KeyCode) -> Option<Key> {
    Some(match code {
        KeyCode::KeyW => Key::W,
        KeyCode::KeyA => Key::A,
        KeyCode::KeyS => Key::S,
        KeyCode::KeyD => Key::D,
        KeyCode::KeyQ => Key::Q,
        KeyCode::KeyE => Key::E,
        KeyCode::AltLeft => Key::LeftAlt,
        KeyCode::ControlLeft => Key::LeftCtrl,
        KeyCode::ShiftLeft => Key::LeftShift,
        KeyCode::Space => Key::Space,
        KeyCode::KeyV => Key::V,
        KeyCode::KeyR => Key::R,
        KeyCode::KeyF => Key::F,
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera_rig::CameraRig;

    #[test]
    fn number_keys_choose_camera_presets_and_c_cycles_them() {
        let mut rig = CameraRig::new(renderer::OrbitCamera::default());
        assert_eq!(rig.preset(), CameraPreset::Free);
        let camera_key = |rig: &mut CameraRig, code| {
            if let Some(s) = shortcut(code) {
                crate::app::camera_shortcut(rig, s);
            }
        };
        for (code, preset) in [
            (KeyCode::Digit2, CameraPreset::Side),
            (KeyCode::Digit3, CameraPreset::Top),
            (KeyCode::Digit1, CameraPreset::Follow),
            (KeyCode::KeyC, CameraPreset::Side),
            (KeyCode::Digit4, CameraPreset::Free),
            (KeyCode::KeyC, CameraPreset::Follow),
            (KeyCode::KeyW, CameraPreset::Follow),
        ] {
            camera_key(&mut rig, code);
            assert_eq!(rig.preset(), preset, "after {code:?}");
        }
        // The camera keys steer nothing: they are not the dog's keys.
        for code in [KeyCode::Digit1, KeyCode::Digit2, KeyCode::Digit3, KeyCode::Digit4, KeyCode::KeyC] {
            assert_eq!(map_key(code), None, "{code:?}");
        }
    }
}
