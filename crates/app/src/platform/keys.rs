//! The keys, as winit names them on the desktop and on the web alike: what
//! steers the dog and what is a shortcut.

use controller::Key;
use winit::keyboard::KeyCode;

use crate::app::Shortcut;
use crate::camera_rig::CameraPreset;

/// Esc shows the user's dog; 1–4 choose a camera preset, C the next one.
pub(super) fn shortcut(code: KeyCode) -> Option<Shortcut> {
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
pub(super) fn map_key(code: KeyCode) -> Option<Key> {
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
