"""The sections of a TOML config file (config/trampoline.toml's layout) that the offline commands
read, checked as the server checks them; the defaults without a file."""

from __future__ import annotations

from pathlib import Path


def config_table(path: Path, name: str) -> dict:
    """The ``[name]`` table of a TOML config file ({} when absent)."""
    import tomllib

    from trampoline.errors import InputError

    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"{path}: not a readable TOML file ({exc})") from None
    section = data.get(name, {})
    if not isinstance(section, dict):
        raise InputError(f"{path}: [{name}] is not a table")
    return section


def load_estimator_settings(path: Path | None):
    """The [estimator] section of a TOML config file as estimator.pipeline.EstimatorSettings,
    checked like the server checks it (defaults without a file)."""
    from server.settings import SettingsError, settings_from_mapping
    from trampoline.errors import InputError

    section = config_table(path, "estimator") if path is not None else {}
    try:
        settings = settings_from_mapping({"estimator": section}, base_dir=Path.cwd())
    except SettingsError as exc:
        raise InputError(f"{path}: {exc}") from None
    return settings.estimator.to_estimator()


def load_analytics_settings(path: Path | None):
    """The [analytics] section of a TOML config file as AnalyticsSettings (defaults without a file)."""
    from analytics import AnalyticsSettings
    from trampoline.errors import InputError

    if path is None:
        return AnalyticsSettings()
    section = config_table(path, "analytics")
    try:
        return AnalyticsSettings.from_mapping(section)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{path}: {exc}") from None
