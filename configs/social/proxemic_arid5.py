# Action-aware social costmap for the ARID-5 classes (lowlight_mm.social).
# Build with: SocialCostmap.from_config(Config.fromfile(this).social_costmap)
# Profiles: amplitude = peak cost (nav2 graded, <= 252); front/rear/side =
# variances in m^2 (front stretched by 1 + speed * factor, as in ROS
# ProxemicLayer); lethal_radius in m (cells inside -> 254). The same table is
# lowlight_mm.social.profiles.DEFAULT_PROFILES; its docstring says why each.
social_costmap = dict(
    profiles=dict(
        profiles={
            'jump': dict(amplitude=240, front=1.0, rear=1.0, side=1.0, factor=5,
                         lethal_radius=0.4),
            'pickup': dict(amplitude=200, front=0.5, rear=0.35, side=0.3, factor=5,
                           lethal_radius=0.25),
            'stand up': dict(amplitude=200, front=0.45, rear=0.3, side=0.35, factor=5,
                             lethal_radius=0.25),
            'drink': dict(amplitude=180, front=0.2, rear=0.2, side=0.2, factor=5,
                          lethal_radius=0.0),
            'sit down': dict(amplitude=180, front=0.2, rear=0.2, side=0.2, factor=5,
                             lethal_radius=0.0),
            # fallbacks: an action outside the table, by measured speed ...
            'moving': dict(amplitude=200, front=0.5, rear=0.3, side=0.3, factor=5,
                           lethal_radius=0.25),
            'static': dict(amplitude=180, front=0.25, rear=0.25, side=0.25, factor=5,
                           lethal_radius=0.0),
            # ... and no or unsure recognition (the blend target below `confidence`)
            'unknown': dict(amplitude=220, front=0.6, rear=0.45, side=0.45, factor=5,
                            lethal_radius=0.3),
        },
        confidence=0.6,     # below: w = p / confidence toward 'unknown', parameter-wise
        moving_speed=0.1),  # m/s, 'moving' vs 'static'
    cutoff=10,              # ProxemicLayer default
    speed_threshold=0.1,    # m/s, nav2_social_costmap_plugin's still tolerance
    convention='ros',
    static_unknown='keep')
