"""The page's layout: controls docked left, the 3D scene in the middle, the plots docked right.

At 1280x800 and at 1600x1000 the scene and the first plots share the first view, with nothing
to scroll: viser's control panel is docked to the left edge (status badges on top, then the
controls in tabs, one screen each), and a second panel holding the live plots is docked to the
right edge, in two tabs (``errors``: ||xi|| and each e_j in its band; ``torques, delays``). The
3D canvas fills what is between them. Both widths are fixed in CSS pixels
(``[layout]`` of ``dashboard.toml``); a user can still drag a panel's edge, minimise or
undock it, as viser allows.

The control panel's width is best one of viser's theme widths (:data:`THEME_WIDTHS`): a page
docks it at the theme's width and then applies ``set_width``, and viser 1.1's page sometimes
misses the second step on load (seen in Chromium: 1 page in 3 opened 320 px wide with the
theme at 256 px and ``set_width(300)``), so a page's panel, and the scene beside it, had one
of two widths. With the theme at the width set, every page shows the same.

A control's hint (viser draws it as a tooltip above the control, over the row above: the one
a person reads next) is shown to the right of the control panel instead, level with the
control (:func:`hint_css`).

Tabs of the control panel, in order: ``Run`` (pause/resume/reset, demo motion, record and
download, speed, F_h and the handle), ``Channel`` (delays, jitter, loss), ``Gains`` (the
controller and its gains) and ``Setup`` (envelope, torque limit, single steps, scenario).
"""

from __future__ import annotations

import viser

TABS = ("Run", "Channel", "Gains", "Setup")
#: viser's control panel widths by theme name, px (16 px em: 16, 20, 24 em).
THEME_WIDTHS = {"small": 256, "medium": 320, "large": 384}
PLOT_TABS = {"errors": viser.Icon.CHART_LINE, "torques, delays": viser.Icon.CHART_DOTS}


#: The gap between the control panel's edge (and its 4 px divider) and a hint beside it, px.
HINT_GAP = 12


def hint_css(controls_width: float) -> str:
    """A style sheet that moves the control panel's hints beside it.

    viser 1.1 shows a control's ``hint`` in a Mantine tooltip placed above the control (it
    has no placement option), 15rem wide: the tooltips of the panel's controls are the only
    ones with that width in their inline style (the charts' "Expand plot" tooltip has none).
    Each is moved to the right of the panel (``left`` overrides the placement's) and down by
    its own height and the arrow's offset, so its top is level with the control's top; its
    arrow points left, at the panel."""
    left = int(controls_width) + 4 + HINT_GAP
    hint = '.mantine-Tooltip-tooltip[style*="15rem"]'
    return (
        f"<style>{hint} {{ left: {left}px !important;"
        " transform: translateY(calc(100% + 7px)); }"
        f" {hint} .mantine-Tooltip-arrow {{ left: -4px !important; right: auto !important;"
        " top: 12px !important; bottom: auto !important; }</style>"
    )


class Layout:
    """The two docked panels and the containers the dashboard's parts are built in.

    ``tabs[name]`` is a tab of the control panel and ``plots`` the plot panel's tab: enter
    one (``with layout.tabs["Run"]:``) to add GUI elements to it.
    """

    def __init__(
        self, server: viser.ViserServer, controls_width: float, plots_width: float
    ) -> None:
        gui = server.gui
        theme = min(THEME_WIDTHS, key=lambda name: abs(THEME_WIDTHS[name] - controls_width))
        gui.configure_theme(control_width=theme, show_share_button=False)
        gui.set_panel_label("teleop-live")
        gui.main_panel.dock_left()
        gui.main_panel.set_width(controls_width)
        self.hints = gui.add_html(hint_css(controls_width), order=9)
        """The style sheet placing the hints (:func:`hint_css`), an empty line of the panel."""
        self.tab_group = gui.add_tab_group(order=10)
        self.tabs: dict[str, viser.GuiTabHandle] = {
            name: self.tab_group.add_tab(name) for name in TABS
        }
        self.plot_panel = gui.add_panel()
        self.plots: dict[str, viser.GuiTabHandle] = {
            name: self.plot_panel.add_tab(name, icon) for name, icon in PLOT_TABS.items()
        }
        """The plot panel's tabs: ||xi|| and the errors in their bands first, then the torques
        and delays (a hidden tab's charts cost the browser nothing to redraw)."""
        self.plot_panel.dock_right()
        self.plot_panel.set_width(plots_width)
