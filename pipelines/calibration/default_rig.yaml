# The simulated rig's true geometry (rhecs::DefaultRig::rig(): paper §9, domain/README.md §2.6), both heads at
# pan = tilt = 0, as saveStereoRig writes it; tests/unit/test_stereo_rig.cpp checks it still equals
# DefaultRig. The calibration of the recordings pipelines/sim_view.yaml makes.
# rhecs stereo rig calibration (Tsai model; see core/include/rhecs/domain/stereo_rig.hpp)
cameras:
  - name: left
    focal_m: 0.0080000000000000002
    scale_x: 1
    pitch_m: [7.5000000000000002e-06, 7.5000000000000002e-06]
    centre_px: [320, 240]
    kappa_per_m2: 1200
    size_px: [640, 480]
    rotation_xyz_rad: [2.6344941491974563, 1.2402032405136281, 1.0397219228988024]
    translation_m: [-0.016439898730535727, 0.00077748390387410993, 1.0546227407222495]
  - name: right
    focal_m: 0.0080000000000000002
    scale_x: 1
    pitch_m: [7.5000000000000002e-06, 7.5000000000000002e-06]
    centre_px: [320, 240]
    kappa_per_m2: 1200
    size_px: [640, 480]
    rotation_xyz_rad: [-2.6344941491974563, 1.2402032405136281, 2.1018707306909907]
    translation_m: [0.016439898730535727, 0.00077748390387410993, 1.0546227407222495]
