"""Map and route formats: RGeoJSON, GeoJSON, OpenStreetMap files, route exports."""
