"""The jinja2 templates and static files of the site (installed as ``coopws.site_templates``)."""
